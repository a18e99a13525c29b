site_name: beliefplan
site_description: Belief-space manipulation planning with haptic perception of deformable food
docs_dir: docs
site_dir: site
strict: true
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to guides:
      - Overview: guide.md
      - Probe and perceive: how-to/perceive.md
      - Run, compare, report: how-to/run.md
      - Reward tables: how-to/rewards.md
      - Change the kitchen: how-to/kitchen.md
      - Gymnasium: how-to/gymnasium.md
      - Your own planners and perceivers: how-to/extend.md
  - Reference (CLI, JSON, files): reference.md
  - Your robot, properties, foods: your-robot.md
  - Robots and difficulty: robots.md
  - Benchmark protocol: protocol.md
  - Figures (perception, speed): figures.md
  - Design and choices: design.md
  - API reference:
      - The package: api/beliefplan.md
      - The kitchen (sim): api/sim.md
      - Data: api/data.md
      - Perception: api/perception.md
      - Beliefs: api/belief.md
      - Reward tables: api/rewards.md
      - Tasks: api/tasks.md
      - Planning: api/planning.md
      - Experiments: api/experiment.md
      - Reporting: api/reporting.md
      - Gymnasium: api/envs.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.docs-src]  # the package as installed (docs/hooks.py lays it out)
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
