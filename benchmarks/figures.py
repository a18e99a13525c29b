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
}
NAMES = {"greedy": "greedy", "svr-nn": "SVR-NN", "random": "Random", "mc": "mc",
         "pouct": "pouct"}
BLOCK = re.compile(r"(<!-- figures: (?P<name>[\w./-]+) -->\n)(?P<body>.*?)(<!-- /figures -->)",
                   re.S)


def load(name: str) -> dict:
    path = RESULTS_DIR / f"{name}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SystemExit(f"figures: {path} cannot be read ({exc.strerror}); store the "
                         f"output of: {RESULTS[name]}") from None


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _ci(pair) -> str:
    return f"[{100 * pair[0]:.1f}, {100 * pair[1]:.1f}]"


def _p(p: float) -> str:
    return f"{p:.2f}" if p >= 0.01 else f"{p:.1e}"


def _count(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.1f} %)" if n else "0/0"


def _step3(g: dict) -> str:
    steps = g["steps"]
    return _pct(steps[min(2, len(steps) - 1)]["best"])


def strategies(d: dict) -> str:
    """Success, its interval, regret, successes a probe made, best action by step 3."""
    n = d["trials"]
    rows = ["| strategy | success | 95 % CI | regret | successes a probe made | "
            "best action by step 3 |", "|---|---|---|---|---|---|"]
    for s, g in d["strategies"].items():
        regret = f"{100 * g['regret']:.1f} points" if "regret" in g else "—"
        rows.append(f"| {NAMES.get(s, s)} | {_count(g['successes'], n)} | "
                    f"{_ci(g['ci95_success'])} | {regret} | {g['successes_by_probe']} | "
                    f"{_step3(g)} |")
    o = d.get("oracle")
    if o:
        rows.append(f"| oracle: the true category's best action | "
                    f"{_count(round(o['best_action_rate'] * n), n)} | | | | |")
        rows.append(f"| oracle: some task action | "
                    f"{_count(round(o['any_action_rate'] * n), n)} | | | | |")
    return "\n".join(rows)


def outcomes(d: dict) -> str:
    """Success, failure (with its interval) and undecided: the food task's table."""
    rows = ["| strategy | success | failure | 95 % CI of failure | undecided | "
            "best task action by step 3 |", "|---|---|---|---|---|---|"]
    for s, g in d["strategies"].items():
        rows.append(f"| {NAMES.get(s, s)} | {g['successes']} ({_pct(g['success_rate'])}) | "
                    f"{g['failures']} ({_pct(g['failure_rate'])}) | {_ci(g['ci95_failure'])} | "
                    f"{g['undecided']} ({_pct(g['undecided_rate'])}) | {_step3(g)} |")
    o = d.get("oracle")
    if o:
        rows.append(f"| oracle | some task action works on {_pct(o['any_action_rate'])}, the "
                    f"true category's best on {_pct(o['best_action_rate'])} | | | | |")
    return "\n".join(rows)


def paired(d: dict) -> str:
    """Every pair's discordant trials and exact McNemar p, also counting only the
    successes the task action made."""
    rows = ["| pair | succeed only under the first / only under the second | "
            "exact McNemar p |", "|---|---|---|"]
    for key, note in (("paired", ""), ("paired_by_task_action",
                                       ", successes the task action made")):
        for p in d.get(key, []):
            rows.append(f"| {NAMES.get(p['a'], p['a'])} vs {NAMES.get(p['b'], p['b'])}{note} "
                        f"| {p['a_only']} / {p['b_only']} | {_p(p['p_value'])} |")
    return "\n".join(rows)


def headline(d: dict) -> str:
    """The README's short table: success and interval, and the oracle's bound."""
    n = d["trials"]
    rows = ["| strategy | salad success | 95 % CI |", "|---|---|---|"]
    for s, g in d["strategies"].items():
        name = "greedy (the paper's planner)" if s == "greedy" else NAMES.get(s, s)
        rows.append(f"| {name} | {_count(g['successes'], n)} | {_ci(g['ci95_success'])} |")
    o = d.get("oracle")
    if o:
        from beliefplan.experiment.results import wilson_interval

        k = round(o["any_action_rate"] * n)
        rows.append(f"| oracle (some task action works) | {_count(k, n)} | "
                    f"{_ci(wilson_interval(k, n))} |")
    return "\n".join(rows)


def tables_compared(a: dict, b: dict) -> str:
    """Success with the expert table and with the learned one, side by side."""
    n = a["trials"]
    rows = ["| strategy | expert table | learned table | 95 % CI (learned) | "
            "regret (learned) |", "|---|---|---|---|---|"]
    for s, g in b["strategies"].items():
        e = a["strategies"][s]
        regret = f"{100 * g['regret']:.1f} points" if "regret" in g else "—"
        rows.append(f"| {NAMES.get(s, s)} | {_count(e['successes'], n)} | "
                    f"{_count(g['successes'], n)} | {_ci(g['ci95_success'])} | {regret} |")
    for key, label in (("best_action_rate", "best action of the table"),
                       ("any_action_rate", "some task action")):
        if a.get("oracle") and b.get("oracle"):
            rows.append(f"| oracle: {label} | {_count(round(a['oracle'][key] * n), n)} | "
                        f"{_count(round(b['oracle'][key] * n), n)} | | |")
    return "\n".join(rows)


def table_ii(d: dict, default: str = "rbf C+E+D") -> str:
    """Table II: test NRMSE per action and row, pooled ellipsoid coverage, the mean
    predictor; the default row in bold."""
    actions = sorted(d["mean_predictor"])
    rows_of = list(dict.fromkeys(r for a in actions for r in d["actions"][a]))
    out = [f"| row | {' | '.join(actions)} | coverage 50 / 90 |",
           "|---|" + "---|" * (len(actions) + 1)]

    def num(x: float) -> str:
        return f"{x:.3f}".lstrip("0")

    for row in rows_of:
        cov = d.get("coverage", {}).get(row, {}).get("pooled")
        c = (f"{cov['0.5']:.2f} / {cov['0.9']:.2f}".replace("0.", ".") if cov else "")
        cells = [num(d["actions"][a][row]) for a in actions]
        if row == default:
            out.append(f"| **{row}** (default) | " + " | ".join(f"**{x}**" for x in cells)
                       + f" | **{c}** |")
        else:
            out.append(f"| {row} | " + " | ".join(cells) + f" | {c} |")
    out.append("| mean predictor | " + " | ".join(num(d["mean_predictor"][a]) for a in actions)
               + " | |")
    return "\n".join(out)


#: Block name -> how to render it.
RENDER = {
    "salad-expert/headline": lambda: headline(load("salad-expert")),
    "salad-expert/strategies": lambda: strategies(load("salad-expert")),
    "salad-expert/paired": lambda: paired(load("salad-expert")),
    "salad-learned/compared": lambda: tables_compared(load("salad-expert"),
                                                      load("salad-learned")),
    "salad-learned/paired": lambda: paired(load("salad-learned")),
    "food-expert/outcomes": lambda: outcomes(load("food-expert")),
    "food-expert/paired": lambda: paired(load("food-expert")),
    "salad-tree/strategies": lambda: strategies(load("salad-tree")),
    "salad-tree/paired": lambda: paired(load("salad-tree")),
    "perception/table-ii": lambda: table_ii(load("perception")),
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
