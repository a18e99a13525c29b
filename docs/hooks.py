"""MkDocs hook: the package as installed, for the API reference.

``sim/``, ``tasks/`` and ``rewards/`` sit beside ``beliefplan/`` in the checkout and are
mapped into the package at install (``package-dir`` in pyproject.toml), which griffe's
static analysis cannot follow. Before the build, ``.docs-src/beliefplan`` is laid out as
the installed package would be, with links into the checkout (nothing is copied), and
mkdocs.yml points mkdocstrings there.
"""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAGE = ROOT / ".docs-src"
MAPPED = ("sim", "tasks", "rewards")


def on_startup(**kwargs) -> None:
    shutil.rmtree(STAGE, ignore_errors=True)
    pkg = STAGE / "beliefplan"
    pkg.mkdir(parents=True)
    for entry in sorted((ROOT / "beliefplan").iterdir()):
        if entry.name != "__pycache__":
            (pkg / entry.name).symlink_to(entry)
    for name in MAPPED:
        (pkg / name).symlink_to(ROOT / name)
