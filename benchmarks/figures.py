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
import math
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
    "bench-planner": "python benchmarks/bench_planner.py --json",
    "bench-tiger": "PYTHONHASHSEED=0 python benchmarks/bench_tiger.py --episodes 100 --json",
    "bench-perception": "python benchmarks/bench_perception.py --speed --json",
    "bench-latent": "python benchmarks/bench_latent.py --full --json",
    "pr2-calibration": "python benchmarks/bench_difficulty.py pr2 --effort-errors "
                       "0.003,0.01,0.03 --json",
    "difficulty-levels": "python benchmarks/bench_difficulty.py find --robots panda --json",
    "difficulty-planners": "python benchmarks/bench_difficulty.py planners --robots panda "
                           "--levels d1,d80,d70 --tasks salad --seeds 1-10 --out sweep --json "
                           "> salad.json && python benchmarks/bench_difficulty.py planners "
                           "--robots panda --levels d80 --tasks food --seeds 1-3 --strategies "
                           "greedy,greedy-safe,svr-nn,random,mc-safe --out sweep "
                           "--append salad.json --json > axis.json && python "
                           "benchmarks/bench_difficulty.py planners --robots panda --levels "
                           "d80 --tasks food --seeds 1-3 --outcomes instance --strategies "
                           "mc-safe,greedy-safe,svr-nn,random,greedy --planner-options "
                           "'{\"mc-safe\": {\"no_act_value\": 0.3}, \"greedy-safe\": "
                           "{\"max_steps\": 3, \"no_act_value\": 0.3}}' --out sweep "
                           "--append axis.json --json",
    "difficulty-pouct": "python benchmarks/bench_difficulty.py planners --robots panda "
                        "--levels d80 --tasks salad --seeds 1-10 --strategies "
                        "pouct-safe,greedy-safe,mc-safe --out sweep-pouct --json",
    "difficulty-instance-pairs": "python benchmarks/bench_difficulty.py pair --runs "
                                 "sweep/panda-d80-food,sweep/panda-d80-food-instance --json",
    "transfer": "pip install aeon && python benchmarks/bench_transfer.py --real --json",
    "transfer-kitchen": "python benchmarks/bench_transfer.py --labs squeeze --seeds 0 "
                        "--kitchen spectra,time,frequency --json",
    "transfer-kitchen-seed1": "python benchmarks/bench_transfer.py --labs squeeze --seeds 0 "
                              "--kitchen spectra,time,frequency --kitchen-seed 1 --json",
    "transfer-kitchen-seed2": "python benchmarks/bench_transfer.py --labs squeeze --seeds 0 "
                              "--kitchen spectra,time,frequency --kitchen-seed 2 --json",
    "pr2-perception": "beliefplan perception --robot pr2 --json",
    "pr2-salad": "beliefplan run salad --robot pr2 --seeds 1-10 --json",
    "pr2-food": "beliefplan run food --robot pr2 --seeds 1-3 --json",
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


def _outcome_row(name: str, g: dict, counts: bool = False) -> str:
    """A strategy's success, failure (with its interval), undecided and best by step 3."""
    def cell(count: str, rate: str) -> str:
        return f"{g[count]} ({_pct(g[rate])})" if counts else _pct(g[rate])

    return (f"| {name} | {cell('successes', 'success_rate')} | "
            f"{cell('failures', 'failure_rate')} | {_ci(g['ci95_failure'])} | "
            f"{cell('undecided', 'undecided_rate')} | {_step3(g)} |")


def outcomes(d: dict) -> str:
    """Success, failure (with its interval) and undecided: the food task's table."""
    rows = ["| strategy | success | failure | 95 % CI of failure | undecided | "
            "best task action by step 3 |", "|---|---|---|---|---|---|"]
    for s, g in d["strategies"].items():
        rows.append(_outcome_row(NAMES.get(s, s), g, counts=True))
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


def _pair(d: dict, a: str, b: str, key: str = "paired") -> dict:
    return next(p for p in d[key] if {p["a"], p["b"]} == {a, b})


def _discordant(d: dict, a: str, b: str, key: str = "paired") -> tuple[int, int, float]:
    """Trials only ``a`` succeeded on, only ``b`` did, and the exact McNemar p."""
    p = _pair(d, a, b, key)
    mine, theirs = (p["a_only"], p["b_only"]) if p["a"] == a else (p["b_only"], p["a_only"])
    return mine, theirs, p["p_value"]


def _versus(d: dict, a: str, b: str, key: str = "paired") -> str:
    """'x against y discordant trials, p = ...' with a's count first."""
    mine, theirs, p = _discordant(d, a, b, key)
    return f"{mine} against {theirs} discordant trials, p = {_p(p)}"


def _beats(d: dict, a: str, b: str) -> bool:
    mine, theirs, p = _discordant(d, a, b)
    return p < 0.05 and mine > theirs


def readme_summary(salad: dict, learned: dict, food: dict) -> str:
    """The README's paragraph under the headline table, in words."""
    g, s = salad["strategies"]["greedy"], salad["strategies"]["svr-nn"]
    n = salad["trials"]
    own_g = g["successes"] - g["successes_by_probe"]
    own_s = s["successes"] - s["successes_by_probe"]
    verb = lambda b: "beats" if _beats(salad, "greedy", b) else "does not beat"  # noqa: E731
    lg, ls = learned["strategies"]["greedy"], learned["strategies"]["svr-nn"]
    fg, fs, fr = (food["strategies"][k] for k in ("greedy", "svr-nn", "random"))
    least = fg["failure_rate"] < min(fs["failure_rate"], fr["failure_rate"])
    return (
        f"Greedy {verb('random')} Random ({_versus(salad, 'greedy', 'random')}) and "
        f"{verb('svr-nn')} SVR-NN ({_versus(salad, 'greedy', 'svr-nn')}); "
        f"{s['successes_by_probe']} of SVR-NN's successes are objects its random probe had "
        f"already torn or broken, and counting only successes the task action made greedy "
        f"has {own_g} against {own_s} "
        f"({_versus(salad, 'greedy', 'svr-nn', 'paired_by_task_action')}).\n"
        f"With a reward table learned from the kitchen's outcomes instead of the expert's "
        f"(`beliefplan learn-rewards`), greedy reaches {_count(lg['successes'], n)}, "
        f"{_ci(lg['ci95_success'])}, against SVR-NN's {_count(ls['successes'], n)} "
        f"({_versus(learned, 'greedy', 'svr-nn')}). On `food` "
        f"({food['trials']:,} trials per strategy, expert table) greedy fails "
        f"{'least, ' if least else ''}{_pct(fg['failure_rate'])} {_ci(fg['ci95_failure'])} "
        f"against SVR-NN's {_pct(fs['failure_rate'])} and Random's "
        f"{_pct(fr['failure_rate'])}, leaving {_pct(fg['undecided_rate'])} of its trials "
        f"undecided.")


def horizon(paper: dict, aware: dict) -> str:
    """Food on the evaluation seeds: the paper's greedy, greedy that knows the horizon, and
    SVR-NN (the same trials)."""
    rows = ["| strategy | success | failure | 95 % CI of failure | undecided | "
            "best task action by step 3 |", "|---|---|---|---|---|---|"]
    for name, g in (("greedy (the paper's)", paper["strategies"]["greedy"]),
                    ("greedy, knowing the horizon", aware["strategies"]["greedy"]),
                    ("SVR-NN", paper["strategies"]["svr-nn"])):
        rows.append(_outcome_row(name, g))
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


def _num(x: float) -> str:
    return f"{x:.3f}".lstrip("0") if x < 1 else f"{x:.3f}"


def default_seeds(rows: list[tuple[str, dict]], default: str = "rbf C+E+D") -> str:
    """The default perceiver's test NRMSE and pooled coverage on several data-set seeds."""
    actions = sorted(rows[0][1]["mean_predictor"])
    out = [f"| data set | {' | '.join(actions)} | coverage 50 / 90 |",
           "|---|" + "---|" * (len(actions) + 1)]
    for name, d in rows:
        cov = d["coverage"][default]["pooled"]
        out.append(f"| {name} | " + " | ".join(_num(d["actions"][a][default]) for a in actions)
                   + f" | {_num(cov['0.5'])[:3]} / {_num(cov['0.9'])[:3]} |")
    return "\n".join(out)


def feature_usage(d: dict) -> str:
    """Per action, the kept features and their share per Table I input (both arms)."""
    out = ["| action | kept features | share per input |", "|---|---|---|"]
    for a, u in sorted(d["feature_usage"].items()):
        shares = sorted(u["inputs"].items(), key=lambda kv: -kv[1])
        out.append(f"| {a} | {u['n_features']} | "
                   + ", ".join(f"{k} {v:.2f}".replace("0.", ".") for k, v in shares) + " |")
    return "\n".join(out)


def coverage_by_action(d: dict, default: str = "rbf C+E+D") -> str:
    """The default's share of test labels inside the 50 % and 90 % ellipsoids, per action."""
    cov = d["coverage"][default]
    out = ["| action | test probes | inside 50 % | inside 90 % |", "|---|---|---|---|"]
    for a, c in sorted(cov["actions"].items()):
        out.append(f"| {a} | {c['n']} | {c['0.5']:.2f} | {c['0.9']:.2f} |")
    p = cov["pooled"]
    out.append(f"| pooled | {p['n']} | {p['0.5']:.2f} | {p['0.9']:.2f} |")
    return "\n".join(out)


#: Latent report rows: (JSON key, label), per backend.
LATENT_ROWS = {
    "group-vae": [("content_mse", "content MSE"), ("style_mse", "style MSE"),
                  ("plain_vae_mse", "plain sequential VAE (20-D) MSE"),
                  ("kalman_content_mse", "content MSE, Kalman accumulation"),
                  ("content_std", "content std (context)"),
                  ("kalman_content_std", "content std (Kalman)")],
    "latent-filter": [("content_mse", "content y MSE"), ("style_mse", "style z (filtered) MSE"),
                      ("plain_vae_mse", "plain sequential VAE (26-D) MSE"),
                      ("content_std", "y std")],
}


def latent_report(d: dict) -> str:
    """MSE over the six labels and the latent spread after each probe; coverage."""
    its = d["iterations"]
    out = ["| after probe | " + " | ".join(str(i["probe"]) for i in its) + " |",
           "|---|" + "---|" * len(its)]
    for key, label in LATENT_ROWS[d["backend"]]:
        if key in its[0]:
            fmt = (lambda v: f"{v:.4f}".lstrip("0")) if key.endswith("mse") else (
                lambda v: f"{v:.3f}".lstrip("0"))
            out.append(f"| {label} | " + " | ".join(fmt(i[key]) for i in its) + " |")
    out.append("| labels inside the 50 % / 90 % ellipsoid | " + " | ".join(
        f"{i['coverage_50']:.2f} / {i['coverage_90']:.2f}" for i in its) + " |")
    out.append("| test sequences | " + " | ".join(str(i["sequences"]) for i in its) + " |")
    return "\n".join(out)


def latent_summary(rows: list[dict]) -> str:
    """Category accuracy and silhouette of the final content; the nu-SVR beside it."""
    out = ["| backend | category accuracy (logistic regression on the final content) | "
           "silhouette | the default nu-SVR on the same test probes (one each): MSE / NRMSE |",
           "|---|---|---|---|"]
    for d in rows:
        sil = "—" if d["silhouette"] is None else f"{d['silhouette']:.2f}"
        out.append(f"| {d['backend']} | {100 * d['classification_accuracy']:.1f} % | {sil} | "
                   f"{d['svr_mse']:.4f} / {d['svr_nrmse']:.3f} |")
    return "\n".join(out)


def by_perception(rows: list[tuple[str, dict]]) -> str:
    """Salad success per perception backend (the same trials and seeds), the strategies
    every row ran, greedy's probe-made successes and its paired test against SVR-NN."""
    strategies = [s for s in NAMES if all(s in d["strategies"] for _, d in rows)]
    n = rows[0][1]["trials"]
    out = ["| perception | " + " | ".join(f"{NAMES[s]}" for s in strategies)
           + " | greedy: successes a probe made | greedy vs SVR-NN (discordant, p) |",
           "|---|" + "---|" * (len(strategies) + 2)]
    for name, d in rows:
        g = d["strategies"]
        mine, theirs, p = _discordant(d, "greedy", "svr-nn")
        out.append(f"| {name} | " + " | ".join(
            f"{_count(g[s]['successes'], n)} {_ci(g[s]['ci95_success'])}" for s in strategies)
            + f" | {g['greedy']['successes_by_probe']} | {mine} / {theirs}, p = {_p(p)} |")
    return "\n".join(out)


def probe_speed(d: dict) -> str:
    """Probe cost per physics step against bare stepping, and the API floor."""
    out = ["| action | probe µs/step | bare µs/step | probe / bare (target ≤ 1.5) | "
           "floor / bare |", "|---|---|---|---|---|"]
    for a, r in d["ratio"].items():
        out.append(f"| {a} | {d['probe_us_per_step'][a]:.0f} | {d['bare_us_per_step'][a]:.0f} "
                   f"| {r:.2f} | {d['floor'][a]:.2f} |")
    if "dataset_s" in d:
        out.append(f"| the 941-probe data set, 2 workers | {d['dataset_s']:.0f} s | | | |")
    return "\n".join(out)


def planner_speed(d: dict) -> str:
    """Lookahead decisions against the recursion they replaced, in the same run."""
    out = ["| mc decision (20 components, 8 observations per probe) | median ms | "
           "the recursion (reference), ms | speed-up |", "|---|---|---|---|"]
    for k, ms in d["mc_ms"].items():
        ref = d["mc_reference_ms"][k]
        out.append(f"| {k} | {ms:.1f} | {ref:.1f} | {ref / ms:.1f} |")
    g = d["greedy_ms"].get("20 components, 1000 samples")
    if g is not None:
        out.append(f"| greedy, 20 components, 1000 samples | {g:.2f} | | |")
    return "\n".join(out)


def tiger_speed(d: dict) -> str:
    """Simulations per second against pomdp_py's POUCT, the ceiling of any search calling
    the Python model, and the values reached."""
    out = ["| depth | ours sims/s | pomdp_py sims/s | ours / pomdp_py (target ≥ 10) | "
           "ceiling / pomdp_py | value, ours | value, pomdp_py | difference / combined SE |",
           "|---|---|---|---|---|---|---|---|"]
    for depth, ours in d["sims_per_s"]["ours"].items():
        theirs = d["sims_per_s"]["pomdp_py"].get(depth)
        ceiling = d.get("ceiling", {}).get(depth)
        v = {k: d["value"][k].get(depth) for k in ("ours", "pomdp_py")}
        val = {k: f"{x[0]:.2f} ± {x[1]:.2f}" if x else "—" for k, x in v.items()}
        z = "—"
        if v["ours"] and v["pomdp_py"]:
            (m1, s1), (m2, s2) = v["ours"], v["pomdp_py"]
            z = f"{(m1 - m2) / math.hypot(s1, s2):+.2f}"
        out.append(f"| {depth} | {ours:,.0f} | "
                   + (f"{theirs:,.0f} | {ours / theirs:.1f}" if theirs else "— | —")
                   + (f" | {ceiling:.1f}" if ceiling else " | —")
                   + f" | {val['ours']} | {val['pomdp_py']} | {z} |")
    return "\n".join(out)


def fit_speed(p: dict, lat: dict) -> str:
    """Fit time of each default model, the latent models' convolution floor, and one
    observe."""
    out = ["| model | fit (s, 2 cores; target ≤ 180 for a latent model) | floor: its "
           "convolutions alone (s) | observe one probe (ms) |", "|---|---|---|---|"]
    for name, t in p["fit_s"].items():
        out.append(f"| nu-SVR, {name} | {t:.0f} | | {p['observe_ms'][name]:.2f} |")
    how = "" if lat.get("fit_measured") else " (epochs × median epoch)"
    for b, t in lat["fit_s"].items():
        obs = lat["observe_ms"].get(b, {})
        floor = lat.get("floor_fit_s", {}).get(b)
        out.append(f"| {b}{how} | {t:.0f} | " + (f"{floor:.0f}" if floor else "—")
                   + f" | {obs.get('first probe', float('nan')):.2f} "
                   f"({obs.get('with context', float('nan')):.2f} with a context) |")
    return "\n".join(out)


def _food(c: str) -> str:
    return c.replace("_", " ")


def outcome_matrix(d: dict) -> str:
    """Success (%) of every task action on every training category's instances."""
    m = d["matrix"]
    actions = list(next(iter(m.values())))
    rows = [f"| category | {' | '.join(a.replace('_', ' ') for a in actions)} |",
            "|---|" + "---|" * len(actions)]
    for c, row in m.items():
        rows.append(f"| {_food(c)} | "
                    + " | ".join(f"{100 * row[a]['success_rate']:.0f}" for a in actions) + " |")
    return "\n".join(rows)


def outcome_summary(d: dict) -> str:
    """A blind pick's success, each table's best action's, and where the best one fails."""
    rows = ["| pick | succeeds on (mean over categories and subgoals) | "
            "best action below 75 % |", "|---|---|---|"]
    rows.append(f"| blind: any of the subgoal's task actions | {_pct(d['blind_success_mean'])} "
                "| |")
    for name, t in d["tables"].items():
        weak = ", ".join(f"{_food(c)} {sg} ({a.replace('_', ' ')}: {100 * r:.0f} %)"
                         for c, sg, a, r in t["weak"]) or "none"
        rows.append(f"| the {name} table's best action for the prototype | "
                    f"{_pct(t['mean'])} | {weak} |")
    return "\n".join(rows)


def outcome_failures(d: dict, below: float = 0.75) -> str:
    """The physical reasons behind every category and action that succeeds on fewer than
    75 % of the instances, one row per reason (its commonest failure there)."""
    by_reason: dict[str, list[str]] = {}
    for c, row in d["matrix"].items():
        for a, cell in row.items():
            if cell["success_rate"] < below:
                # the kitchen's reason ends with its masked figure, "(saw tear ratio #)"
                reason = re.sub(r"\s*\([^()]*#\)$", "", cell["commonest_failure"])
                by_reason.setdefault(reason, []).append(
                    f"{_food(c)} {a.replace('_', ' ')} {100 * cell['success_rate']:.0f} %")
    rows = ["| commonest failure | where (category, task action, success) |", "|---|---|"]
    for reason, where in sorted(by_reason.items(), key=lambda kv: -len(kv[1])):
        rows.append(f"| {reason} | {', '.join(where)} |")
    return "\n".join(rows)


def _training(d: dict) -> dict:
    return {c: r for c, r in d["categories"].items() if "in_training" in r}


def unseen_table(d: dict) -> str:
    """Leave one category out: successes held out, in training, and the oracle's bound."""
    strategies = [s for s in NAMES if s in next(iter(d["categories"].values()))["held_out"]]
    n = next(iter(d["categories"].values()))["held_out"][strategies[0]]["trials"]
    trained = [s for s in strategies if s != "random"]
    rows = [f"| held-out category (successes of {n}) | "
            + " | ".join(NAMES[s] for s in strategies) + " | "
            + " | ".join(f"{NAMES[s]}, in training" for s in trained)
            + " | oracle (some action) |", "|---|" + "---|" * (len(strategies)
                                                              + len(trained) + 1)]
    for c, r in d["categories"].items():
        h, i = r["held_out"], r.get("in_training")
        name = _food(c) if i else f"**{_food(c)}** (never in training)"
        rows.append(f"| {name} | " + " | ".join(str(h[s]["success"]) for s in strategies)
                    + " | " + " | ".join(str(i[s]["success"]) if i else "—" for s in trained)
                    + f" | {100 * h['oracle_any']:.0f} % |")
    return "\n".join(rows)


def unseen_totals(d: dict) -> str:
    """Pooled over the held-out training categories: held out against in training."""
    rows = ["| strategy | held out | 95 % CI | in training | 95 % CI |", "|---|---|---|---|---|"]
    cats = _training(d)
    from beliefplan.experiment.results import wilson_interval

    for s in next(iter(cats.values()))["held_out"]:
        if s not in NAMES:
            continue
        cells = []
        for where in ("held_out", "in_training"):
            k = sum(r[where][s]["success"] for r in cats.values())
            n = sum(r[where][s]["trials"] for r in cats.values())
            cells += [_count(k, n), _ci(wilson_interval(k, n))]
        rows.append(f"| {NAMES[s]} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def unseen_paired(d: dict) -> str:
    """Held out: greedy against each baseline, per category (discordant trials, McNemar p)."""
    first = next(iter(d["categories"].values()))["held_out"]["paired"]
    rows = ["| held-out category | " + " | ".join(f"greedy vs {NAMES.get(p['b'], p['b'])}"
                                                 for p in first) + " |",
            "|---|" + "---|" * len(first)]
    for c, r in d["categories"].items():
        rows.append(f"| {_food(c)} | " + " | ".join(
            f"{p['a_only']} / {p['b_only']}, p = {_p(p['p_value'])}"
            for p in r["held_out"]["paired"]) + " |")
    return "\n".join(rows)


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
    return run["task"] + (", instance" if run.get("outcomes") == "instance" else "")


#: The pairs the axis's targets are about (the stored results hold every pair).
_AXIS_PAIRS = {frozenset(p) for p in (
    ("greedy", "svr-nn"), ("greedy", "greedy-1probe"), ("greedy", "mc"),
    ("greedy-safe", "greedy"), ("greedy-safe", "greedy-1probe"), ("greedy-safe", "svr-nn"),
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


def difficulty_instance_pairs(d: dict) -> str:
    """Each strategy's food outcomes over the category (a) and over the instance (b), the
    same trials paired."""
    rows = ["| strategy | outcome | over the category | over the instance | discordant "
            "(category only / instance only) | exact McNemar p |", "|---|---|---|---|---|---|"]
    for r in d["pairs"]:
        rows.append(f"| {NAMES.get(r['strategy'], r['strategy'])} | {r['outcome']} | "
                    f"{r['a']} / {r['trials']} | {r['b']} / {r['trials']} | {r['a_only']} / "
                    f"{r['b_only']} | {_p(r['p_value'])} |")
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
    runs = sorted((r for r in d["runs"] if r["task"] == task and r["robot"] == robot),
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
    "speed/planner": lambda: planner_speed(load("bench-planner")),
    "speed/tiger": lambda: tiger_speed(load("bench-tiger")),
    "speed/fit": lambda: fit_speed(load("bench-perception"), load("bench-latent")),
    "pr2-calibration/distance": lambda: pr2_calibration(load("pr2-calibration")),
    "difficulty/perception": lambda: difficulty_perception(load("difficulty-levels")),
    "difficulty/levels": lambda: difficulty_levels(load("difficulty-levels")),
    "difficulty/planners": lambda: difficulty_planners(load("difficulty-planners")),
    "difficulty/paired": lambda: difficulty_paired(load("difficulty-planners")),
    "difficulty/figure": lambda: difficulty_figure(load("difficulty-planners")),
    "difficulty-pouct/planners": lambda: difficulty_planners(load("difficulty-pouct")),
    "difficulty-pouct/paired": lambda: difficulty_paired(load("difficulty-pouct")),
    "difficulty/instance-pairs": lambda: difficulty_instance_pairs(
        load("difficulty-instance-pairs")),
    "transfer/labs": lambda: transfer_labs(load("transfer")),
    "transfer/real": lambda: transfer_real(load("transfer")),
    "transfer/kitchen": lambda: transfer_kitchen([load(f"transfer-kitchen{s}")
                                                  for s in ("", "-seed1", "-seed2")]),
    "pr2-perception/table-ii": lambda: table_ii(load("pr2-perception")),
    "pr2-salad/strategies": lambda: strategies(load("pr2-salad")),
    "pr2-salad/paired": lambda: paired(load("pr2-salad")),
    "pr2-food/outcomes": lambda: outcomes(load("pr2-food")),
    "pr2-food/paired": lambda: paired(load("pr2-food")),
    "latent/salad": lambda: by_perception([("svr (the default nu-SVR)", load("salad-expert")),
                                           ("group-vae", load("salad-group-vae")),
                                           ("latent-filter", load("salad-latent-filter"))]),
}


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
            "mean | ridge on the same features | default / ridge (paired p) | 50 / 90 % "
            "coverage | chosen |", "|---|---|---|---|---|---|---|"]
    for r in d["real"]:
        rows.append(f"| {r['data']} ({r['n_train']} / {r['n_test']}, {r['channels']} x "
                    f"{r['length']}) | {r['default_rmse']:.4g} | {r['mean_rmse']:.4g} | "
                    f"{r['ridge_rmse']:.4g} | {r['ratio_to_ridge']:.3f} "
                    f"({_p(r['paired_p']['ridge'])}) | {_pct(r['coverage']['0.5'])} / "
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
