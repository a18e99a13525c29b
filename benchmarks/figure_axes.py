"""The pages' tables of the robot profiles and the difficulty axis (the PR2's calibration, the
levels, the planners along the axis and its SVG figure) and of perception's transfer to a
lab's recordings, rendered from stored results as :mod:`figure_tables` renders the rest.
"""

from __future__ import annotations

import math

from figure_tables import NAMES, _ci, _num, _p, _pct

_TABLE_II_ACTIONS = ("pierce", "split", "bend", "cut")


def pr2_calibration(d: dict) -> str:
    """Linear Table II under the PR2 per candidate effort error, against the paper's."""
    rows = ["| feature set | the paper (pierce / split / bend / cut) | "
            + " | ".join(f"effort error {100 * r['effort_error']:g} %" for r in d["pr2"])
            + " |", "|---|---|" + "---|" * len(d["pr2"])]
    for row, paper in d["paper"].items():
        cells = [" / ".join(f"{paper[a]:.2f}" for a in _TABLE_II_ACTIONS)]
        for r in d["pr2"]:
            ours = " / ".join(f"{r['actions'][a][row]:.2f}" for a in _TABLE_II_ACTIONS)
            cells.append(f"{ours} ({r['distance']['rows'][row]:+.3f})")
        rows.append(f"| {row} | " + " | ".join(cells) + " |")
    rows.append("| RMS distance over the 28 cells | | "
                + " | ".join(f"{r['distance']['rms']:.3f}" for r in d["pr2"]) + " |")
    return "\n".join(rows)


def _setting(r: dict) -> str:
    return f"x{r['sensor_noise']:g} / x{r['variability']:g}"


def difficulty_perception(d: dict) -> str:
    """Perception at each setting the level search measured, per robot."""
    rows = ["| robot | noise / variability | one probe names the category | held-out NRMSE "
            "(pierce / split / bend / cut) | coverage 50 / 90 % |", "|---|---|---|---|---|"]
    for r in sorted(d["rows"], key=lambda r: (r["robot"], r["variability"],
                                              r["sensor_noise"])):
        nrmse = " / ".join(f"{r['nrmse'][a]:.3f}" for a in _TABLE_II_ACTIONS)
        rows.append(f"| {r['robot']} | {_setting(r)} | {_pct(r['naming']['rate'])} | {nrmse} "
                    f"| {_pct(r['coverage']['0.5'])} / {_pct(r['coverage']['0.9'])} |")
    return "\n".join(rows)


def difficulty_levels(d: dict) -> str:
    rows = ["| robot | level | multiplier s | one probe names the category (seed 0) |",
            "|---|---|---|---|"]
    for robot, found in d["levels"].items():
        for f in found:
            rows.append(f"| {robot} | d{round(100 * f['target'])} | {f['level']:g} | "
                        f"{_pct(f['rate'])} |")
    return "\n".join(rows)


def difficulty_planners(d: dict) -> str:
    """Each strategy's headline rate per robot, level and task, with the oracle's bounds."""
    rows = ["| robot | level | task (trials) | strategy | success | failure | 95 % CI of "
            "the headline | failures a probe spoiled | best by step 3 |",
            "|---|---|---|---|---|---|---|---|---|"]
    for run in d["runs"]:
        head = "ci95_failure" if run["task"] == "food" else "ci95_success"
        first = True
        for s, g in run["strategies"].items():
            where = (f"| {run['robot']} | {run['level']} | {_axis_task(run)} ({run['trials']}) "
                     if first else "| | | ")
            first = False
            rows.append(f"{where}| {NAMES.get(s, s)} | {_pct(g['success_rate'])} | "
                        f"{_pct(g['failure_rate'])} | {_ci(g[head])} | {g['spoiled']} | "
                        f"{_pct(g['best_by_step3'])} |")
        o = run.get("oracle")
        if o:
            rows.append(f"| | | | oracle | some action {_pct(o['any_action_rate'])}, "
                        f"table-best {_pct(o['best_action_rate'])} | | | | |")
    return "\n".join(rows)


def _axis_task(run: dict) -> str:
    """A run's task, marked where it planned over instances (``--outcomes instance``)."""
    kind = run.get("outcomes", "category")
    return run["task"] + ("" if kind == "category" else ", " + kind.replace("-", " + "))


#: The pairs the axis's targets are about (the stored results hold every pair).
_AXIS_PAIRS = {frozenset(p) for p in (
    ("greedy", "svr-nn"), ("greedy", "greedy-1probe"), ("greedy", "mc"),
    ("greedy-safe", "greedy"), ("greedy-safe", "greedy-1probe"), ("greedy-safe", "svr-nn"),
    ("greedy-safe", "greedy-safe-1probe"), ("greedy-1probe", "greedy-safe-1probe"),
    ("mc-safe", "greedy"), ("mc-safe", "greedy-safe"), ("mc-safe", "mc"),
    ("mc-safe", "svr-nn"), ("pouct-safe", "greedy-safe"), ("pouct-safe", "mc-safe"))}


def difficulty_paired(d: dict) -> str:
    """The paired tests the axis's targets name, per run (all of a run's pairs where fewer
    than three of them are the targets')."""
    rows = ["| robot | level | task | pair | discordant trials (a only / b only) | exact "
            "McNemar p |", "|---|---|---|---|---|---|"]
    for run in d["runs"]:
        chosen = [p for p in run["paired"] if frozenset((p["a"], p["b"])) in _AXIS_PAIRS]
        for p in chosen if len(chosen) >= 3 else run["paired"]:
            rows.append(f"| {run['robot']} | {run['level']} | {_axis_task(run)} | "
                        f"{NAMES.get(p['a'], p['a'])} vs {NAMES.get(p['b'], p['b'])} | "
                        f"{p['a_only']} / {p['b_only']} | {_p(p['p_value'])} |")
    return "\n".join(rows)


def difficulty_instance_pairs(d: dict, a: str = "over the category",
                              b: str = "over the instance") -> str:
    """Each strategy's outcomes in two runs of the same trials (``a`` and ``b``, named by
    the columns' headings: the category and the instance by default), paired."""
    short = (a.split()[-1], b.split()[-1])
    rows = [f"| strategy | outcome | {a} | {b} | discordant ({short[0]} only / {short[1]} "
            "only) | exact McNemar p |", "|---|---|---|---|---|---|"]
    for r in d["pairs"]:
        rows.append(f"| {NAMES.get(r['strategy'], r['strategy'])} | {r['outcome']} | "
                    f"{r['a']} / {r['trials']} | {r['b']} / {r['trials']} | {r['a_only']} / "
                    f"{r['b_only']} | {_p(r['p_value'])} |")
    return "\n".join(rows)


def difficulty_failures(d: dict) -> str:
    """A run's failures per strategy by the kitchen's reason, with the categories struck."""
    rows = ["| run | strategy | the kitchen's reason | failures (of the trials) | categories |",
            "|---|---|---|---|---|"]
    for run, per in d.items():
        name = run.rsplit("/", 1)[-1]
        for s, g in per.items():
            for i, r in enumerate(g["reasons"]):
                cats = ", ".join(f"{c.replace('_', ' ')} {n}" for c, n in r["categories"].items())
                head = (f"| {name} | {NAMES.get(s, s)} ({g['failures']} of {g['trials']}) "
                        if i == 0 else "| | ")
                name = ""
                rows.append(f"{head}| {r['reason']} | {r['failures']} "
                            f"({_pct(r['failures'] / g['trials'])}) | {cats} |")
    return "\n".join(rows)


#: Line colours of the axis figure, by strategy (the order of first appearance otherwise).
_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
            "#7f7f7f", "#bcbd22", "#17becf")
#: The axis's level names, by the multiplier a run's ``level`` stands for.
_LEVEL_ORDER = ("d1", "d90", "d80", "d70")


def difficulty_figure(d: dict, task: str = "salad", robot: str = "panda") -> str:
    """Success rate against level, one line per strategy, the oracle's bounds shaded.

    Written as SVG text here, not through matplotlib: the pages are checked against
    their results as text, and matplotlib's SVG output changes between its releases.
    """
    runs = sorted((r for r in d["runs"] if r["task"] == task and r["robot"] == robot
                   and r.get("outcomes", "category") == "category"),  # one line per level
                  key=lambda r: _LEVEL_ORDER.index(r["level"]))
    if not runs:
        return f"(no {robot} {task} runs stored)"
    w, h, left, right, top, bottom = 660, 300, 50, 230, 15, 40
    lo = min(min(g["success_rate"] for g in r["strategies"].values()) for r in runs)
    lo = math.floor(lo * 10) / 10
    hi = 1.0
    xs = [left + (w - left - right) * (i / max(1, len(runs) - 1)) for i in range(len(runs))]

    def y(v):
        return top + (h - top - bottom) * (hi - v) / (hi - lo)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
           f'viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">']
    at = list(zip(xs, runs, strict=True))
    for k in range(int(round((hi - lo) * 10)) + 1):
        v = lo + k / 10
        out.append(f'<line x1="{left}" x2="{w - right}" y1="{y(v):.1f}" y2="{y(v):.1f}" '
                   f'stroke="#eeeeee"/><text x="{left - 6}" y="{y(v) + 4:.1f}" '
                   f'text-anchor="end">{100 * v:.0f} %</text>')
    band = [(x, y(r["oracle"]["any_action_rate"])) for x, r in at]
    band += [(x, y(r["oracle"]["best_action_rate"])) for x, r in reversed(at)]
    out.append('<polygon fill="#dddddd" fill-opacity="0.8" points="'
               + " ".join(f"{a:.1f},{b:.1f}" for a, b in band) + '"/>')
    for x, r in at:
        label = "x1" if r["level"] == "d1" else r["level"]
        out.append(f'<text x="{x:.1f}" y="{h - bottom + 16}" text-anchor="middle">'
                   f'{label}</text>')
    names = list(dict.fromkeys(s for r in runs for s in r["strategies"]))
    for i, s in enumerate(names):
        colour = _COLOURS[i % len(_COLOURS)]
        pts = [(x, y(r["strategies"][s]["success_rate"])) for x, r in at
               if s in r["strategies"]]
        out.append(f'<polyline fill="none" stroke="{colour}" stroke-width="2" points="'
                   + " ".join(f"{a:.1f},{b:.1f}" for a, b in pts) + '"/>')
        out += [f'<circle cx="{a:.1f}" cy="{b:.1f}" r="3" fill="{colour}"/>' for a, b in pts]
        out.append(f'<text x="{w - right + 8}" y="{top + 14 * i + 8}" fill="{colour}">'
                   f'{NAMES.get(s, s)}</text>')
    n = len(names)
    out.append(f'<rect x="{w - right + 8}" y="{top + 14 * n}" width="10" height="10" '
               f'fill="#dddddd"/><text x="{w - right + 22}" y="{top + 14 * n + 9}">oracle: '
               'table-best to some action</text>')
    out.append(f'<text x="{left + (w - left - right) / 2:.1f}" y="{h - 6}" '
               f'text-anchor="middle">difficulty level ({robot}, {task} success, '
               f'{runs[0]["trials"]} trials per point)</text>')
    out.append("</svg>")
    return "".join(out)


def _sig(x: float) -> str:
    return f"{x:.3g}"


def transfer_labs(d: dict) -> str:
    """The default against the training mean and the physical model, per synthetic lab."""
    rows = ["| lab (unit) | default RMSE | training mean | physical model | Table I + RBF "
            "| default / mean | default / physical | 50 / 90 % coverage | chosen (per seed) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for lab, m in d["summary"].items():
        runs = [r for r in d["labs"] if r["lab"] == lab]
        chosen = "; ".join(f"{r['choice']['feature_family']} {r['choice']['kernel']}"
                           for r in runs)
        ratios = ", ".join(f"{r['ratio_to_physical']:.2f}" for r in runs)
        unit = runs[0]["unit"]
        rows.append(f"| {lab}{f' ({unit})' if unit else ''} | {_sig(m['default_rmse'])} | "
                    f"{_sig(m['mean_rmse'])} | {_sig(m['physical_rmse'])} | "
                    f"{_sig(m['kitchen_config_rmse'])} | {m['ratio_to_mean']:.2f} | "
                    f"{m['ratio_to_physical']:.2f} ({ratios}) | {_pct(m['coverage']['0.5'])} / "
                    f"{_pct(m['coverage']['0.9'])} | {chosen} |")
    return "\n".join(rows)


def transfer_real(d: dict) -> str:
    """The default on aeon's bundled regression series against the mean and a ridge."""
    rows = ["| data set (train / test series, channels x length) | default RMSE | training "
            "mean | ridge on the same features | default / ridge [95 % CI] | paired p "
            "(Wilcoxon; t) | 50 / 90 % coverage | chosen |", "|---|---|---|---|---|---|---|---|"]
    for r in d["real"]:
        lo, hi = r["ratio_ci95"]["ridge"]
        rows.append(f"| {r['data']} ({r['n_train']} / {r['n_test']}, {r['channels']} x "
                    f"{r['length']}) | {r['default_rmse']:.4g} | {r['mean_rmse']:.4g} | "
                    f"{r['ridge_rmse']:.4g} | {r['ratio_to_ridge']:.3f} [{lo:.2f}, {hi:.2f}] | "
                    f"{_p(r['paired_p']['ridge'])}; {_p(r['paired_t_p']['ridge'])} | "
                    f"{_pct(r['coverage']['0.5'])} / "
                    f"{_pct(r['coverage']['0.9'])} | {r['choice']['feature_family']} "
                    f"{r['choice']['kernel']} |")
    return "\n".join(rows)


def transfer_kitchen(runs: list[dict]) -> str:
    """Table II's default row against the same perceiver searching feature families."""
    first = runs[0]["kitchen"]
    acts = list(first["actions"])
    rows = ["| data set | model | " + " | ".join(acts) + " | fit |",
            "|---" * (len(acts) + 3) + "|"]
    for run in runs:
        k = run["kitchen"]
        seed = f"seed {k['seed']}" + (" (development)" if k["seed"] == 0 else "")
        for name, label in (("default", "default (spectra, RBF)"),
                            ("searched", f"searched ({', '.join(k['families'])})")):
            rows.append(f"| {seed} | {label} | "
                        + " | ".join(_num(k["actions"][a][name]) for a in acts)
                        + f" | {k[f'{name}_fit_s']:.0f} s |")
    chosen = "; ".join(f"{a}: {', '.join(first['actions'][a]['chosen'])}" for a in acts)
    return "\n".join(rows) + ("\n\nChosen on seed 0 per property (hardness, plasticity, "
                             "elasticity, tensile strength, brittleness, adhesiveness): "
                             f"{chosen}.")
