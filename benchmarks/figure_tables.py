"""The figure tables and the one SVG figure the pages publish, rendered from stored results.

Pure functions of the ``--json`` outputs in ``docs/results/`` (dicts in, Markdown or SVG
text out); :mod:`figures` (``benchmarks/figures.py``) loads the results and puts each
rendering between its page's ``<!-- figures: BLOCK -->`` markers.
"""

from __future__ import annotations

import math
import re

#: How the pages name each strategy.
NAMES = {"greedy": "greedy", "svr-nn": "SVR-NN", "random": "Random", "mc": "mc",
         "pouct": "pouct"}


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


def probe_profiles(d: dict) -> str:
    """Each robot profile's probe cost per physics step against bare stepping, measured
    interleaved in one run, and its median over the actions against the Panda's."""
    robots = list(d["by_robot"])
    out = ["| action | " + " | ".join(f"{r}: probe / bare" for r in robots) + " |",
           "|---|" + "---|" * len(robots)]
    for a in d["by_robot"][robots[0]]:
        out.append(f"| {a} | " + " | ".join(f"{d['by_robot'][r][a]:.2f}" for r in robots)
                   + " |")
    out.append("| median, as a multiple of the Panda's (target ≤ 1.05) | "
               + " | ".join(f"{d['profile_cost'][r]:.3f}" for r in robots) + " |")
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



def lab_fit_speed(d: dict) -> str:
    """Fit time of the default on a lab's 60 probes, one thread against two."""
    six = d["six_properties"]
    rounds = ", ".join(f"{a:.1f} / {b:.1f}" for a, b in zip(six["rounds"]["1"],
                                                           six["rounds"]["2"], strict=True))
    out = ["| lab, 60 probes | fit, n_jobs=1 (s) | fit, n_jobs=2 (s) | 2 / 1 | rounds (1 / 2) |",
           "|---|---|---|---|---|",
           f"| IMU taps, 6 properties (target < {six['target_s']:.0f} s) | "
           f"{six['fit_s']['1']:.1f} | {six['fit_s']['2']:.1f} | {six['ratio_2_to_1']:.2f} | "
           f"{rounds} |"]
    for lab, t in d["labs_fit_s"].items():
        out.append(f"| {lab}, 1 property | | {t:.1f} | | |")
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
