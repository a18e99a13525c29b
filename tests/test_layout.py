"""The package's layout: layers import only lower layers, no private names cross folders,
no import cycles, and the subpackages are found from the checkout root."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Source folders and the package each one installs as (pyproject.toml's package-dir).
SOURCES = {"beliefplan": "beliefplan", "sim": "beliefplan.sim", "tasks": "beliefplan.tasks",
           "rewards": "beliefplan.rewards"}
#: The layers, lowest first; a folder may import its own layer's base modules and any
#: folder of a lower layer (docs/design.md draws the same picture).
LAYERS = {
    "base": 0,        # errors, properties, recording, io, jsonfile, validation, __version__
    "sim": 1, "rewards": 1, "perception": 1, "belief": 1,
    "tasks": 2, "data": 2, "planning": 2,
    "experiment": 3,
    "reporting": 4, "envs": 4, "agent": 4,
    "cli": 5, "commands": 5, "init": 5,
}
BASE = ("errors", "properties", "recording", "io", "jsonfile", "validation")


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "base"  # ``from beliefplan import __version__``
    if parts[1] in BASE:
        return "base"
    if parts[1] == "cli":
        return "cli"
    return parts[1]


def _modules():
    for folder, package in SOURCES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT / folder).with_suffix("").parts
            if rel == ("__init__",):
                name, layer = package, "init" if package == "beliefplan" else None
            else:
                name = ".".join([package, *(p for p in rel if p != "__init__")])
                layer = None
            yield name, layer or _layer(name), path


def _imports(path: Path):
    """Every ``beliefplan`` import of a file: (module, names), function-level ones too."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and \
                node.module.split(".")[0] == "beliefplan":
            yield node.module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "beliefplan":
                    yield a.name, []


MODULES = list(_modules())


def test_every_folder_has_a_layer():
    assert {layer for _, layer, _ in MODULES} <= set(LAYERS)


def test_layers_import_only_lower_layers():
    wrong = []
    for name, layer, path in MODULES:
        for mod, _ in _imports(path):
            target = _layer(mod)
            if target != layer and LAYERS[target] >= LAYERS[layer]:
                wrong.append(f"{name} ({layer}) imports {mod} ({target})")
    assert wrong == []


def test_no_private_names_cross_folders():
    wrong = []
    for name, layer, path in MODULES:
        for mod, names in _imports(path):
            if _layer(mod) == layer:
                continue
            wrong += [f"{name} imports {mod}.{n}" for n in names
                      if n.startswith("_") and not n.startswith("__")]
    assert wrong == []


def _cycles(graph: dict) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, cycles = {}, {}, set(), [], []

    def enter(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        return v, iter(sorted(graph[v]))

    for root in sorted(graph):
        if root in index:
            continue
        work = [enter(root)]
        while work:
            node, it = work[-1]
            for w in it:
                if w not in index:
                    work.append(enter(w))
                    break
                if w in on:
                    low[node] = min(low[node], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while not comp or comp[-1] != node:
                        comp.append(stack.pop())
                        on.discard(comp[-1])
                    if len(comp) > 1:
                        cycles.append(sorted(comp))
    return cycles


def test_no_import_cycles():
    # the root package is left out: it runs before any of its modules (``__version__`` is
    # set before it imports anything) and imports the others lazily
    known = {name for name, _, _ in MODULES} - {"beliefplan"}
    graph = {name: set() for name in known}
    for name, _, path in MODULES:
        if name not in known:
            continue
        for mod, names in _imports(path):
            # ``from beliefplan.x import y`` imports the module x.y when there is one
            targets = [t for t in (f"{mod}.{n}" for n in names) if t in known] or [mod]
            graph[name].update(t for t in targets if t in known and t != name)
    assert _cycles(graph) == []


def test_the_cycle_check_can_fail():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("sub", ["sim", "tasks", "rewards"])
def test_subpackages_import_from_the_checkout_root(sub):
    # as after ``pip install .``: -c puts the checkout root first on the path, and without
    # an editable install's finder nothing maps sim/, tasks/, rewards/ into the package
    code = ("import sys, pathlib; sys.meta_path[:] = [f for f in sys.meta_path if "
            "'editable' not in repr(f)]; "
            f"import beliefplan.{sub} as m; print(pathlib.Path(m.__file__).resolve().parent)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True)
    assert Path(out.stdout.strip()) == ROOT / sub
