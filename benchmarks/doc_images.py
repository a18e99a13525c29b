"""Draw the pictures of the docs site into ``docs/img/``, and check that the pages show them.

Two kinds of picture, each named in :data:`IMAGES` with the command that made it:

- From stored results only (no simulation), as ``benchmarks/figures.py`` renders its tables:
  ``table2-heatmap.png`` (Table II, ``docs/results/perception.json``) and ``food-steps.png``
  (the per-step shares of the food task, ``docs/results/food-expert.json``; the paper's
  Figs. 10 and 11). The command behind each stored result is ``figures.RESULTS``.
- From a small real run, drawn by the package's own report: ``kitchen.png`` and
  ``belief.png`` are ``kitchen.png`` and ``belief_evolution.png`` of ``beliefplan report``
  on the run directory of :data:`RUN` (seeded: the same run gives the same pictures; the
  first run on a machine fits the default models, a few minutes, then they are cached).

    python benchmarks/doc_images.py                     # every image (runs the small salad)
    python benchmarks/doc_images.py --only stored       # the two from docs/results/ only
    python benchmarks/doc_images.py --run-dir DIR       # report an existing run, no new run
    python benchmarks/doc_images.py --check             # exit 1 when a page and docs/img/
                                                        # disagree (the tests run it)

``--check`` simulates nothing and compares no image bytes (matplotlib's output differs
between its versions): it fails when a page references an image ``docs/img/`` lacks, when an
image there is referenced by no page or named by no command here, when one outgrows
:data:`MAX_BYTES`, or when a stored-results image was drawn from another version of its
result (each records its result's digest in a PNG text chunk, ``Source``).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import re
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
IMG = DOCS / "img"
MAX_BYTES = 200_000
DPI = 100

#: The small run the kitchen and belief pictures come from (RUN_DIR: a fresh directory).
RUN = ("beliefplan run salad --trials 6 --strategies greedy --seed 0 --out RUN_DIR "
       "--workers 1")
REPORT = "beliefplan report RUN_DIR"


def _figures():
    """benchmarks/figures.py, for its loader and its command per stored result."""
    spec = importlib.util.spec_from_file_location("figures", ROOT / "benchmarks" / "figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


#: Image drawn from stored results -> its result (docs/results/NAME.json).
STORED = {"table2-heatmap.png": "perception", "food-steps.png": "food-expert"}
#: Image in docs/img -> the command that made it.
IMAGES = {
    **{name: f"python benchmarks/doc_images.py --only stored, from docs/results/{result}.json "
             f"(the output of: {_figures().RESULTS[result]})" for name, result in STORED.items()},
    "kitchen.png": f"{RUN} && {REPORT} (RUN_DIR/report/kitchen.png)",
    "belief.png": f"{RUN} && {REPORT} (RUN_DIR/report/belief_evolution.png)",
}
#: Our name -> the report's file.
FROM_REPORT = {"kitchen.png": "kitchen.png", "belief.png": "belief_evolution.png"}

#: Okabe & Ito's colour-blind-safe palette: not yet acted, best task action, another.
STEP_COLOURS = {"info": "#BBBBBB", "best": "#0072B2", "other": "#E69F00"}
STEP_LABELS = {"info": "still probing (no task action yet)",
               "best": "done: the best task action for the true category",
               "other": "done: another task action"}
TEXT_ON = {"info": "black", "best": "white", "other": "black"}

# Markdown images ![alt](path "title") and HTML <img src="path">
_MD_IMAGE = re.compile(r"!\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HTML_IMAGE = re.compile(r"<img\b[^>]*\bsrc=\"([^\"]+)\"", re.I)


# --------------------------------------------------------------------------- the check
def references() -> dict[Path, list[str]]:
    """Per image under docs/img/ that a page of docs/ references, the pages that do."""
    out: dict[Path, list[str]] = {}
    for page in sorted(DOCS.rglob("*.md")):
        text = page.read_text(encoding="utf-8")
        for m in [*_MD_IMAGE.finditer(text), *_HTML_IMAGE.finditer(text)]:
            src = m.group(1).split("#")[0].split("?")[0]
            if "://" in src or src.startswith("data:"):
                continue
            target = (page.parent / src).resolve()
            if target.is_relative_to(IMG.resolve()):
                out.setdefault(target, []).append(page.relative_to(ROOT).as_posix())
    return out


def check() -> list[str]:
    """One line per disagreement between the pages, docs/img/ and :data:`IMAGES`."""
    problems = []
    refs = references()
    for target, pages in sorted(refs.items()):
        if not target.is_file():
            problems.append(f"docs/img/{target.relative_to(IMG.resolve()).as_posix()} is "
                            f"referenced by {', '.join(pages)} but missing; run python "
                            "benchmarks/doc_images.py")
    on_disk = sorted(p for p in IMG.rglob("*") if p.is_file()) if IMG.is_dir() else []
    for path in on_disk:
        rel = path.relative_to(IMG).as_posix()
        if path.resolve() not in refs:
            problems.append(f"docs/img/{rel} is referenced by no page; show it or delete it")
        if rel not in IMAGES:
            problems.append(f"docs/img/{rel} has no command in benchmarks/doc_images.py "
                            "IMAGES")
        if rel in STORED and _png_text(path).get("Source") != _source(STORED[rel]):
            problems.append(f"docs/img/{rel} is out of date with docs/results/"
                            f"{STORED[rel]}.json; run python benchmarks/doc_images.py "
                            "--only stored")
        if path.stat().st_size > MAX_BYTES:
            problems.append(f"docs/img/{rel} is {path.stat().st_size:,} bytes, over "
                            f"{MAX_BYTES:,}")
    return problems


# ------------------------------------------------------------------- stored results
def _figure(w: float, h: float):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), dpi=DPI)


def _source(result: str) -> str:
    """What a stored-results image records of its input: the result file and its digest."""
    data = (ROOT / "docs" / "results" / f"{result}.json").read_bytes()
    return f"docs/results/{result}.json sha256:{hashlib.sha256(data).hexdigest()[:16]}"


def _png_text(path: Path) -> dict[str, str]:
    """The tEXt chunks of a PNG (read here without matplotlib: the check stays fast)."""
    data, out, at = path.read_bytes(), {}, 8
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        return out
    while at + 8 <= len(data):
        (n,), kind = struct.unpack(">I", data[at:at + 4]), data[at + 4:at + 8]
        if kind == b"tEXt":
            key, _, value = data[at + 8:at + 8 + n].partition(b"\0")
            out[key.decode("latin-1")] = value.decode("latin-1")
        if kind == b"IEND":
            break
        at += 12 + n
    return out


def _save(fig, path: Path, result: str) -> None:
    fig.savefig(path, dpi=DPI, metadata={"Software": None, "Source": _source(result)})


def table2_heatmap(d: dict, default: str = "rbf C+E+D"):
    """Table II as a heat map: feature sets x actions, one panel per kernel (the paper's
    linear nu-SVR rows, the default's RBF rows), one colour scale, NRMSE in each cell."""
    import numpy as np

    actions = sorted(d["mean_predictor"])
    rows = list(dict.fromkeys(r for a in actions for r in d["actions"][a]))
    kernels: dict[str, list[str]] = {}
    for r in rows:  # "C+E" is the linear kernel's row, "rbf C+E" the RBF kernel's
        kernel = r.rpartition(" ")[0]
        kernels.setdefault(kernel or "linear", []).append(r)
    titles = {"linear": "linear ν-SVR (the paper's Table II rows)",
              "rbf": "RBF ν-SVR (outlined: the default)"}
    values = np.array([[d["actions"][a][r] for a in actions] for r in rows])
    vmax = float(np.ceil(values.max() * 20) / 20)  # up to the next .05
    fig = _figure(4.0 + 3.0 * len(kernels), 4.4)
    axes = fig.subplots(1, len(kernels), squeeze=False)[0]
    cmap = "viridis_r"
    image = None
    for ax, (kernel, names) in zip(axes, kernels.items(), strict=True):
        grid = np.array([[d["actions"][a][r] for a in actions] for r in names])
        image = ax.imshow(grid, cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto")
        for i, r in enumerate(names):
            for j, _a in enumerate(actions):
                v = grid[i, j]
                ax.text(j, i, f"{v:.3f}".lstrip("0"), ha="center", va="center", fontsize=9,
                        color="white" if v > 0.55 * vmax else "black",
                        fontweight="bold" if r == default else "normal")
        if default in names:
            i = names.index(default)
            ax.add_patch(_rect(-0.5, i - 0.5, len(actions), 1.0))
        ax.set_xticks(range(len(actions)), actions)
        ax.set_yticks(range(len(names)), [r.rpartition(" ")[2] for r in names])
        ax.tick_params(length=0, labelsize=9)
        ax.set_title(titles.get(kernel, f"{kernel} ν-SVR"), fontsize=10)
        ax.set_xlabel("probe action", fontsize=9)
    axes[0].set_ylabel("Table I feature set", fontsize=9)
    bar = fig.colorbar(image, ax=list(axes), fraction=0.04, pad=0.03)
    bar.set_label("test NRMSE (lower is better)", fontsize=9)
    bar.ax.tick_params(labelsize=8)
    mean = ", ".join(f"{a} {d['mean_predictor'][a]:.3f}".replace(" 0.", " .") for a in actions)
    fig.text(0.01, 0.015, f"{d['n_test']} test probes (split by instance). For scale, the "
             f"training mean predicts with NRMSE {mean}.", fontsize=8)
    fig.subplots_adjust(left=0.11, right=0.86, top=0.92, bottom=0.17, wspace=0.35)
    return fig


def _rect(x: float, y: float, w: float, h: float):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, fill=False, edgecolor="#D55E00", lw=2.5)


def food_steps(d: dict, names: dict[str, str] | None = None):
    """Per strategy and step, the share of trials still probing, done with the best task
    action and done with another (cumulative): the paper's Figs. 10 and 11."""
    import numpy as np

    strategies = list(d["strategies"])
    fig = _figure(2.4 + 2.4 * len(strategies), 3.6)
    axes = fig.subplots(1, len(strategies), sharey=True, squeeze=False)[0]
    for ax, s in zip(axes, strategies, strict=True):
        steps = d["strategies"][s]["steps"]
        x = np.arange(1, len(steps) + 1)
        bottom = np.zeros(len(steps))
        for kind in ("best", "other", "info"):
            v = 100 * np.array([float(step[kind]) for step in steps])
            ax.bar(x, v, 0.7, bottom=bottom, color=STEP_COLOURS[kind], label=STEP_LABELS[kind],
                   edgecolor="white", lw=0.5)
            for xi, b, h in zip(x, bottom, v, strict=True):
                if h >= 7:
                    ax.text(xi, b + h / 2, f"{h:.0f}", ha="center", va="center", fontsize=8,
                            color=TEXT_ON[kind])
            bottom += v
        ax.set_title((names or {}).get(s, s), fontsize=10)
        ax.set_xticks(x)
        ax.set_xlabel("step", fontsize=9)
        ax.set_ylim(0, 100)
        ax.tick_params(labelsize=8)
        ax.spines[["top", "right"]].set_visible(False)
    axes[0].set_ylabel("% of trials", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    order = [labels.index(STEP_LABELS[k]) for k in ("info", "best", "other")]
    fig.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=8,
               loc="lower center", ncol=3, frameon=False, bbox_to_anchor=(0.5, 0.0))
    seeds = d.get("seeds")
    seeds = f"seeds {seeds[0]}-{seeds[-1]}" if isinstance(seeds, list) and seeds else "seed"
    fig.suptitle(f"{d['task']} task, evaluation {seeds}: {d['trials']:,} trials per "
                 f"strategy, at most {d['max_steps']} steps", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.99, top=0.83, bottom=0.24, wspace=0.12)
    return fig


def draw_stored() -> list[Path]:
    fig = _figures()
    IMG.mkdir(parents=True, exist_ok=True)
    draw = {"table2-heatmap.png": table2_heatmap,
            "food-steps.png": lambda d: food_steps(d, fig.NAMES)}
    for name, result in STORED.items():
        _save(draw[name](fig.load(result)), IMG / name, result)
    return [IMG / n for n in STORED]


# ------------------------------------------------------------------------- the run
def _beliefplan() -> list[str]:
    exe = Path(sys.executable).with_name("beliefplan")
    if exe.is_file():
        return [str(exe)]
    return [sys.executable, "-c", "import sys; from beliefplan.cli import main; "
            "sys.exit(main())"]


def _sh(command: str, run_dir: Path) -> None:
    words = [str(run_dir) if w == "RUN_DIR" else w for w in command.split()]
    print("$", shlex.join(words), flush=True)
    args = _beliefplan() + words[1:]
    subprocess.run(args, check=True, cwd=ROOT)


def draw_from_run(run_dir: Path | None) -> list[Path]:
    IMG.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="doc-images-") as tmp:
        if run_dir is None:
            run_dir = Path(tmp) / "run"
            _sh(RUN, run_dir)
        _sh(REPORT, run_dir)  # writes RUN_DIR/report/
        for ours, theirs in FROM_REPORT.items():
            shutil.copyfile(run_dir / "report" / theirs, IMG / ours)
    return [IMG / n for n in FROM_REPORT]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="only check that the pages and docs/img/ agree (no drawing)")
    ap.add_argument("--only", choices=("stored", "run"),
                    help="draw only the images from stored results, or only those of the run")
    ap.add_argument("--run-dir", type=Path,
                    help="report this existing run directory (into DIR/report/) instead of running "
                         "the salad")
    args = ap.parse_args(argv)
    if args.check:
        problems = check()
        for p in problems:
            print(f"doc_images: {p}", file=sys.stderr)
        if problems:
            return 1
        print(f"up to date: {len(IMAGES)} images, each shown on a page")
        return 0
    wrote = []
    if args.only in (None, "stored"):
        wrote += draw_stored()
    if args.only in (None, "run"):
        wrote += draw_from_run(args.run_dir)
    for p in wrote:
        print(f"wrote {p.relative_to(ROOT)} ({p.stat().st_size:,} bytes): {IMAGES[p.name]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
