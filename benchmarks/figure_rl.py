"""The pages' tables and figure of the probe bank: environment speed, and PPO against the
planners on the food task's held-out instances (rendered as :mod:`figure_tables` renders
the rest; the SVG is written as text for the reason :func:`figure_axes.difficulty_figure`
gives)."""

from __future__ import annotations

from figure_axes import _COLOURS
from figure_tables import NAMES, _ci, _p, _pct


def env_speed(d: dict) -> str:
    """Steps per second per mode, the ratios and where a bank step's time goes."""
    s, r, prof, bank = d["steps_per_s"], d["ratios"], d["profile"], d["bank"]
    sync_k = next((k for k in s if k.startswith("bank_sync") and k != "bank_sync2"), None)
    k = sync_k[len("bank_sync"):] if sync_k else None
    rows = ["| mode | steps per second |", "|---|---|",
            f"| live (PyBullet, one process) | {s['live']:,.1f} |",
            *([f"| live, 2 workers (AsyncVectorEnv) | {s['live_vec2']:,.1f} |"]
              if "live_vec2" in s else []),
            f"| bank (one core) | {s['bank']:,.0f} |",
            *([f"| bank, 2 envs in one process (SyncVectorEnv) | {s['bank_sync2']:,.0f} |"]
              if "bank_sync2" in s else []),
            f"| bank, 2 workers, one env each (AsyncVectorEnv) | {s['bank_vec2']:,.0f} |",
            *([f"| bank, {k} envs in one process (SyncVectorEnv) | {s[sync_k]:,.0f} |",
               f"| bank, 2 workers, {int(k) // 2} envs each (BatchedAsyncVectorEnv) | "
               f"{s['bank_batched2']:,.0f} |"] if sync_k else []),
            "", f"Bank over live: {r['bank_over_live']:,.0f} x; two AsyncVectorEnv workers "
            f"over one env: {r['vec2_over_bank']:.2f} x"
            + (f"; two batched workers over one env: {r['batched2_over_bank']:.2f} x, over "
               f"the same {k} envs in one process: {r[f'batched2_over_sync{k}']:.2f} x; two "
               f"live workers over one: {r['live_vec2_over_live']:.2f} x" if sync_k else "")
            + f". Where a bank step's time goes: belief update "
            f"{_pct(prof['belief_update'])}, the observation's checks "
            f"{_pct(prof['observation_checks'])}, the observation vector "
            f"{_pct(prof['observation_vector'])}, the rest (Gymnasium, the policy, "
            f"bookkeeping) {_pct(prof['rest'])}. The bank: {bank['train']} training and "
            f"{bank['test']} test instances, {bank['repeats']} noise repeats, "
            f"{bank['steps']} steps, {bank['bytes'] / 1e6:.0f} MB."]
    return "\n".join(rows)


def _row(name: str, s: dict) -> str:
    return (f"| {name} | {_pct(s['success']['rate'])} {_ci(s['success']['ci95'])} | "
            f"{_pct(s['failure']['rate'])} {_ci(s['failure']['ci95'])} | "
            f"{_pct(s['undecided']['rate'])} | {s['mean_steps']:.2f} |")


def rl_table(d: dict) -> str:
    """Success, failure (95 % Wilson intervals), undecided and steps per strategy."""
    st = d["settings"]
    rows = [f"| strategy ({st['episodes']} held-out episodes) | success | failure within 3 "
            "steps | undecided | actions per episode |", "|---|---|---|---|---|"]
    o = d["oracle"]
    rows.append(f"| oracle (some task action works) | {_pct(o['success']['rate'])} "
                f"{_ci(o['success']['ci95'])} | | | |")
    for name, s in d["planners"].items():
        rows.append(_row(NAMES.get(name, name), s))
    for run in d["ppo"]:
        rows.append(_row(f"MaskablePPO, seed {run['seed']}, {run['curve'][-1]['steps']:,} "
                         "steps", run["curve"][-1]))
    if d.get("paired"):
        rows += ["", "Paired on the same episodes (exact McNemar; the episodes where only "
                 "PPO, or only the planner, succeeded or failed):", "",
                 "| MaskablePPO against | success: PPO only / planner only (p) | failure: "
                 "PPO only / planner only (p) |", "|---|---|---|"]
        by = {}
        for t in d["paired"]:
            by.setdefault((t["a"], t["b"]), {})[t["metric"]] = t
        for (a, b), m in by.items():
            cells = [f"{m[k]['a_only']} / {m[k]['b_only']} ({_p(m[k]['p'])})"
                     for k in ("success", "failure")]
            rows.append(f"| {a.replace('ppo ', '')}, {NAMES.get(b, b)} | {cells[0]} | "
                        f"{cells[1]} |")
    return "\n".join(rows)


def rl_curve(d: dict) -> str:
    """PPO's success and failure against training steps; the planners as flat lines."""
    w, h, left, right, top, bottom = 660, 300, 50, 170, 15, 40
    xmax = d["settings"]["steps"]

    def x(v):
        return left + (w - left - right) * v / xmax

    def y(v):
        return top + (h - top - bottom) * (1.0 - v)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
           f'viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">']
    for k in range(11):
        v = k / 10
        out.append(f'<line x1="{left}" x2="{w - right}" y1="{y(v):.1f}" y2="{y(v):.1f}" '
                   f'stroke="#eeeeee"/><text x="{left - 6}" y="{y(v) + 4:.1f}" '
                   f'text-anchor="end">{100 * v:.0f} %</text>')
    for k in range(6):
        v = xmax * k / 5
        out.append(f'<text x="{x(v):.1f}" y="{h - bottom + 16}" text-anchor="middle">'
                   f'{v / 1000:.0f}k</text>')
    out.append(f'<text x="{(left + w - right) / 2:.1f}" y="{h - 4}" text-anchor="middle">'
               'training steps</text>')
    legend = []
    flat = [("oracle", d["oracle"]["success"]["rate"], "#999999")]
    flat += [(NAMES.get(n, n), s["success"]["rate"], _COLOURS[i + 1])
             for i, (n, s) in enumerate(d["planners"].items())]
    for name, rate, colour in flat:
        out.append(f'<line x1="{left}" x2="{w - right}" y1="{y(rate):.1f}" '
                   f'y2="{y(rate):.1f}" stroke="{colour}" stroke-dasharray="5,3"/>')
        legend.append((f"{name} success", colour, "5,3"))
    for key, dash in (("success", ""), ("failure", "2,2")):
        for run in d["ppo"]:
            pts = " ".join(f"{x(p['steps']):.1f},{y(p[key]['rate']):.1f}" for p in run["curve"])
            out.append(f'<polyline fill="none" stroke="{_COLOURS[0]}" stroke-width="1.5" '
                       f'stroke-dasharray="{dash}" points="{pts}"/>')
        legend.append((f"PPO {key}", _COLOURS[0], dash))
    for i, (label, colour, dash) in enumerate(legend):
        ly = top + 14 * i + 6
        out.append(f'<line x1="{w - right + 10}" x2="{w - right + 34}" y1="{ly}" y2="{ly}" '
                   f'stroke="{colour}" stroke-width="2" stroke-dasharray="{dash}"/>'
                   f'<text x="{w - right + 40}" y="{ly + 4}">{label}</text>')
    out.append("</svg>")
    return "\n".join(out)
