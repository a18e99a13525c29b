"""Regenerate the figure tables of the README and docs/ from stored run outputs.

Each table a page publishes sits between ``<!-- figures: BLOCK -->`` and
``<!-- /figures -->`` and is rendered here from ``docs/results/RESULT.json``: what
``beliefplan run ... --json`` printed for the command :data:`RESULTS` names. So a figure on
a page is never typed by hand: rerun the command, store its output, rerun this script.

    beliefplan run food --seeds 1-10 --json > docs/results/food-expert.json
    python benchmarks/figures.py            # rewrite the blocks
    python benchmarks/figures.py --check    # exit 1 when a page differs (the tests run it)
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

# the renderers live beside this script (benchmarks/ is not a package)
sys.path.insert(0, str(Path(__file__).resolve().parent))
from figure_axes import (
    difficulty_failures,
    difficulty_figure,
    difficulty_instance_pairs,
    difficulty_levels,
    difficulty_paired,
    difficulty_perception,
    difficulty_planners,
    pr2_calibration,
    transfer_kitchen,
    transfer_labs,
    transfer_real,
)
from figure_rl import env_speed, rl_curve, rl_table
from figure_tables import (
    NAMES,  # noqa: F401  (doc_images.py reads the names here)
    by_perception,
    coverage_by_action,
    default_seeds,
    feature_usage,
    fit_speed,
    headline,
    horizon,
    lab_fit_speed,
    latent_report,
    latent_summary,
    outcome_failures,
    outcome_matrix,
    outcome_summary,
    outcomes,
    paired,
    planner_speed,
    probe_profiles,
    probe_speed,
    readme_summary,
    strategies,
    table_ii,
    tables_compared,
    tiger_speed,
    unseen_paired,
    unseen_table,
    unseen_totals,
)

ROOT = Path(__file__).resolve().parent.parent
RESULTS_DIR = ROOT / "docs" / "results"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: The command whose ``--json`` output each stored result is.
RESULTS = {
    "salad-expert": "beliefplan run salad --seeds 1-10 --json",
    "salad-learned": "beliefplan learn-rewards --out learned.json && "
                     "beliefplan run salad --seeds 1-10 --rewards learned.json --json",
    "food-expert": "beliefplan run food --seeds 1-10 --json",
    "salad-tree": "beliefplan run salad --seeds 1-5 --strategies greedy,mc,pouct "
                  "--no-oracle --json",
    "perception": "beliefplan perception --json",
    "outcomes": "beliefplan learn-rewards --out learned.json && "
                "python benchmarks/bench_outcomes.py --tables expert,learned.json --json",
    "unseen": "python benchmarks/bench_unseen.py --seeds 1-3 --reps 3 --json",
    "perception-seed1": "beliefplan perception --seed 1 --kernels rbf --json",
    "perception-seed2": "beliefplan perception --seed 2 --kernels rbf --json",
    "group-vae": "beliefplan perception --perception group-vae --json",
    "latent-filter": "beliefplan perception --perception latent-filter --json",
    "salad-group-vae": "beliefplan run salad --seeds 1-10 --perception group-vae "
                       "--strategies greedy,svr-nn --no-oracle --json",
    "salad-latent-filter": "beliefplan run salad --seeds 1-10 --perception latent-filter "
                           "--strategies greedy,svr-nn --no-oracle --json",
    "food-greedy-horizon": "python -c 'import json, beliefplan; print(json.dumps(beliefplan."
                           "run_task(\"food\", strategies=[\"greedy\"], seeds=\"1-10\", "
                           "oracle=False, planner_options={\"greedy\": {\"max_info_uses\": 1, "
                           "\"max_steps\": 3, \"no_act_value\": 0.0}}).to_dict()))'",
    "bench-probe": "python benchmarks/bench_probe.py --dataset --json",
    "bench-probe-robots": "python benchmarks/bench_probe.py --robots panda,pr2 --repeats 15 "
                          "--json",
    "bench-planner": "python benchmarks/bench_planner.py --json",
    "bench-tiger": "PYTHONHASHSEED=0 python benchmarks/bench_tiger.py --episodes 100 --json",
    "bench-perception": "python benchmarks/bench_perception.py --speed --json",
    "bench-latent": "python benchmarks/bench_latent.py --full --json",
    "pr2-calibration": "python benchmarks/bench_difficulty.py pr2 --effort-errors "
                       "0.003,0.01,0.03 --json",
    "difficulty-levels": "python benchmarks/bench_difficulty.py find --robots panda --json",
    "difficulty-levels-pr2": "python benchmarks/bench_difficulty.py find --robots pr2 --grid "
                             "1.5,2,3 --json",
    "difficulty-planners": "python benchmarks/bench_difficulty.py planners --robots panda "
                           "--levels d1,d80,d70 --tasks salad --seeds 1-10 --out sweep --json "
                           "> salad.json && python benchmarks/bench_difficulty.py planners "
                           "--robots panda --levels d80 --tasks food --seeds 1-3 --strategies "
                           "greedy,greedy-safe,svr-nn,random,mc-safe --out sweep "
                           "--append salad.json --json > axis.json && python "
                           "benchmarks/bench_difficulty.py planners --robots panda --levels "
                           "d80 --tasks food --seeds 1-10 --outcomes instance --strategies "
                           "mc-safe,greedy-safe,svr-nn,random,greedy --planner-options "
                           "'{\"mc-safe\": {\"no_act_value\": 0.3}, \"greedy-safe\": "
                           "{\"max_steps\": 3, \"no_act_value\": 0.3}}' --out sweep "
                           "--append axis.json --json > food.json && python "
                           "benchmarks/bench_difficulty.py planners --robots panda --levels "
                           "d80 --tasks salad --seeds 1-10 --outcomes instance --strategies "
                           "mc-safe,greedy-safe,greedy,svr-nn --planner-options "
                           "'{\"greedy-safe\": {\"max_steps\": 6}}' --out sweep "
                           "--append food.json --json > salad-instance.json && python "
                           "benchmarks/bench_difficulty.py planners --robots panda --levels "
                           "d80 --tasks food --seeds 1-10 --outcomes instance-extent "
                           "--strategies mc-safe,greedy-safe,svr-nn --planner-options "
                           "'{\"mc-safe\": {\"no_act_value\": 0.3}, \"greedy-safe\": "
                           "{\"max_steps\": 3, \"no_act_value\": 0.3}}' --out sweep "
                           "--append salad-instance.json --json",
    "difficulty-pouct": "python benchmarks/bench_difficulty.py planners --robots panda "
                        "--levels d80 --tasks salad --seeds 1-10 --strategies "
                        "pouct-safe,greedy-safe,mc-safe --out sweep-pouct --json",
    "difficulty-1probe": "python benchmarks/bench_difficulty.py planners --robots panda "
                         "--levels d80 --tasks salad --seeds 1-10 --strategies "
                         "greedy-safe,greedy-safe-1probe,greedy,greedy-1probe --out sweep-1probe "
                         "--json > category.json && python benchmarks/bench_difficulty.py "
                         "planners --robots panda --levels d80 --tasks salad --seeds 1-10 "
                         "--outcomes instance --strategies greedy-safe,greedy-safe-1probe "
                         "--planner-options '{\"greedy-safe\": {\"max_steps\": 6}, "
                         "\"greedy-safe-1probe\": {\"max_steps\": 6}}' --out sweep-1probe "
                         "--append category.json --json",
    "difficulty-pr2": "python benchmarks/bench_difficulty.py planners --robots pr2 --levels d80 "
                      "--tasks salad --seeds 1-10 --strategies greedy,greedy-1probe,"
                      "greedy-safe,greedy-safe-1probe,svr-nn,random,mc-safe --out sweep --json "
                      "> category.json && python benchmarks/bench_difficulty.py planners "
                      "--robots pr2 --levels d80 --tasks salad --seeds 1-10 --outcomes "
                      "instance --strategies mc-safe,greedy-safe,greedy,svr-nn "
                      "--planner-options '{\"greedy-safe\": {\"max_steps\": 6}}' --out sweep "
                      "--append category.json --json > salad.json && python "
                      "benchmarks/bench_difficulty.py planners --robots pr2 --levels d80 "
                      "--tasks food --seeds 1-3 --outcomes instance --strategies "
                      "mc-safe,greedy-safe,svr-nn,random,greedy --planner-options "
                      "'{\"mc-safe\": {\"no_act_value\": 0.3}, \"greedy-safe\": "
                      "{\"max_steps\": 3, \"no_act_value\": 0.3}}' --out sweep "
                      "--append salad.json --json > food.json && python "
                      "benchmarks/bench_difficulty.py planners --robots pr2 --levels d80 "
                      "--tasks food --seeds 1-10 --outcomes instance-extent --strategies "
                      "mc-safe --planner-options '{\"mc-safe\": {\"no_act_value\": 0.3}}' "
                      "--out sweep --append food.json --json",
    "difficulty-failures": "python benchmarks/bench_difficulty.py failures --runs "
                           "sweep/panda-d80-food-instance,sweep/panda-d80-food-instance-extent "
                           "--strategies mc-safe,greedy-safe --json",
    "difficulty-extent-pairs": "python benchmarks/bench_difficulty.py pair --runs "
                               "sweep/panda-d80-food-instance,"
                               "sweep/panda-d80-food-instance-extent --json",
    "difficulty-instance-pairs": "python benchmarks/bench_difficulty.py pair --runs "
                                 "sweep/panda-d80-food,sweep/panda-d80-food-instance --json",
    "transfer": "pip install aeon && python benchmarks/bench_transfer.py --real --json",
    "transfer-speed": "python benchmarks/bench_transfer.py --speed --json",
    "transfer-kitchen": "python benchmarks/bench_transfer.py --labs squeeze --seeds 0 "
                        "--kitchen spectra,time,frequency --json",
    "transfer-kitchen-seed1": "python benchmarks/bench_transfer.py --labs squeeze --seeds 0 "
                              "--kitchen spectra,time,frequency --kitchen-seed 1 --json",
    "transfer-kitchen-seed2": "python benchmarks/bench_transfer.py --labs squeeze --seeds 0 "
                              "--kitchen spectra,time,frequency --kitchen-seed 2 --json",
    "pr2-perception": "beliefplan perception --robot pr2 --json",
    "pr2-salad": "beliefplan run salad --robot pr2 --seeds 1-10 --json",
    "pr2-food": "beliefplan run food --robot pr2 --seeds 1-10 --json",
    "bench-env": "beliefplan bank && python benchmarks/bench_env.py --json",
    "rl-baselines": "pip install 'beliefplan[rl]' && python benchmarks/rl_baselines.py --json",
}
BLOCK = re.compile(r"(<!-- figures: (?P<name>[\w./-]+) -->\n)(?P<body>.*?)(<!-- /figures -->)",
                   re.S)


def load(name: str) -> dict:
    path = RESULTS_DIR / f"{name}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SystemExit(f"figures: {path} cannot be read ({exc.strerror}); store the "
                         f"output of: {RESULTS[name]}") from None


#: Block name -> how to render it.
RENDER = {
    "salad-expert/headline": lambda: headline(load("salad-expert")),
    "salad-expert/summary": lambda: readme_summary(load("salad-expert"), load("salad-learned"),
                                                   load("food-expert")),
    "salad-expert/strategies": lambda: strategies(load("salad-expert")),
    "salad-expert/paired": lambda: paired(load("salad-expert")),
    "salad-learned/compared": lambda: tables_compared(load("salad-expert"),
                                                      load("salad-learned")),
    "salad-learned/paired": lambda: paired(load("salad-learned")),
    "food-expert/outcomes": lambda: outcomes(load("food-expert")),
    "food-expert/paired": lambda: paired(load("food-expert")),
    "food-greedy-horizon/compared": lambda: horizon(load("food-expert"),
                                                    load("food-greedy-horizon")),
    "salad-tree/strategies": lambda: strategies(load("salad-tree")),
    "salad-tree/paired": lambda: paired(load("salad-tree")),
    "perception/table-ii": lambda: table_ii(load("perception")),
    "outcomes/matrix": lambda: outcome_matrix(load("outcomes")),
    "outcomes/summary": lambda: outcome_summary(load("outcomes")),
    "outcomes/failures": lambda: outcome_failures(load("outcomes")),
    "unseen/held-out": lambda: unseen_table(load("unseen")),
    "unseen/totals": lambda: unseen_totals(load("unseen")),
    "unseen/paired": lambda: unseen_paired(load("unseen")),
    "perception/seeds": lambda: default_seeds([("seed 0 (development)", load("perception")),
                                               ("seed 1", load("perception-seed1")),
                                               ("seed 2", load("perception-seed2"))]),
    "perception/feature-usage": lambda: feature_usage(load("perception")),
    "perception/coverage": lambda: coverage_by_action(load("perception")),
    "group-vae/report": lambda: latent_report(load("group-vae")),
    "latent-filter/report": lambda: latent_report(load("latent-filter")),
    "latent/summary": lambda: latent_summary([load("group-vae"), load("latent-filter")]),
    "speed/probe": lambda: probe_speed(load("bench-probe")),
    "speed/probe-robots": lambda: probe_profiles(load("bench-probe-robots")),
    "speed/planner": lambda: planner_speed(load("bench-planner")),
    "speed/tiger": lambda: tiger_speed(load("bench-tiger")),
    "speed/fit": lambda: fit_speed(load("bench-perception"), load("bench-latent")),
    "speed/lab-fit": lambda: lab_fit_speed(load("transfer-speed")),
    "pr2-calibration/distance": lambda: pr2_calibration(load("pr2-calibration")),
    "difficulty/perception": lambda: difficulty_perception(load("difficulty-levels")),
    "difficulty/levels": lambda: difficulty_levels(load("difficulty-levels")),
    "difficulty-pr2/perception": lambda: difficulty_perception(load("difficulty-levels-pr2")),
    "difficulty-pr2/levels": lambda: difficulty_levels(load("difficulty-levels-pr2")),
    "difficulty/planners": lambda: difficulty_planners(load("difficulty-planners")),
    "difficulty/paired": lambda: difficulty_paired(load("difficulty-planners")),
    "difficulty/figure": lambda: difficulty_figure(load("difficulty-planners")),
    "difficulty-pouct/planners": lambda: difficulty_planners(load("difficulty-pouct")),
    "difficulty-pouct/paired": lambda: difficulty_paired(load("difficulty-pouct")),
    "difficulty-1probe/planners": lambda: difficulty_planners(load("difficulty-1probe")),
    "difficulty-1probe/paired": lambda: difficulty_paired(load("difficulty-1probe")),
    "difficulty-pr2/planners": lambda: difficulty_planners(load("difficulty-pr2")),
    "difficulty-pr2/paired": lambda: difficulty_paired(load("difficulty-pr2")),
    "difficulty-failures/reasons": lambda: difficulty_failures(load("difficulty-failures")),
    "difficulty/instance-pairs": lambda: difficulty_instance_pairs(
        load("difficulty-instance-pairs")),
    "difficulty/extent-pairs": lambda: difficulty_instance_pairs(
        load("difficulty-extent-pairs"), "over the instance", "instance + extent"),
    "transfer/labs": lambda: transfer_labs(load("transfer")),
    "transfer/real": lambda: transfer_real(load("transfer")),
    "transfer/kitchen": lambda: transfer_kitchen([load(f"transfer-kitchen{s}")
                                                  for s in ("", "-seed1", "-seed2")]),
    "pr2-perception/table-ii": lambda: table_ii(load("pr2-perception")),
    "pr2-salad/strategies": lambda: strategies(load("pr2-salad")),
    "pr2-salad/paired": lambda: paired(load("pr2-salad")),
    "pr2-food/outcomes": lambda: outcomes(load("pr2-food")),
    "pr2-food/paired": lambda: paired(load("pr2-food")),
    "speed/env": lambda: env_speed(load("bench-env")),
    "rl/table": lambda: rl_table(load("rl-baselines")),
    "rl/curve": lambda: rl_curve(load("rl-baselines")),
    "latent/salad": lambda: by_perception([("svr (the default nu-SVR)", load("salad-expert")),
                                           ("group-vae", load("salad-group-vae")),
                                           ("latent-filter", load("salad-latent-filter"))]),
}


def render_page(text: str, where: str) -> str:
    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in RENDER:
            raise SystemExit(f"figures: {where}: unknown block {name!r}; known: "
                             f"{', '.join(RENDER)}")
        return f"{m.group(1)}{RENDER[name]()}\n{m.group(4)}"

    return BLOCK.sub(block, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="only compare: exit 1 when a page differs from its results")
    args = ap.parse_args(argv)
    stale = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        new = render_page(text, str(page.relative_to(ROOT)))
        if new != text:
            stale.append(str(page.relative_to(ROOT)))
            if not args.check:
                page.write_text(new, encoding="utf-8")
    if args.check and stale:
        print(f"figures: out of date with docs/results: {', '.join(stale)}; run "
              "python benchmarks/figures.py", file=sys.stderr)
        return 1
    print(("rewrote " if stale else "up to date: ") + (", ".join(stale) or "every page"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
