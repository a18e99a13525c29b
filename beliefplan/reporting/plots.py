"""The report's figures (:func:`beliefplan.reporting.report.write_report` draws them with
matplotlib's Agg backend), one function per figure, and :func:`line_spectrum`."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.reporting.run import _KINDS, _RESULTS, RunDirectory, _n_trials

__all__ = ["FIGURES", "SUBSPACES", "line_spectrum"]

#: Figure files written, in report order.
FIGURES = ("strategies", "action_shares", "belief_evolution", "categories", "probe_spectrum",
           "kitchen")
#: Property pairs of the belief and category figures (the paper's Fig. 8 shows two).
SUBSPACES = (("hardness", "plasticity"), ("elasticity", "adhesiveness"))

_KIND_COLOURS = {"info": "#9ecae1", "best": "#31a354", "other": "#de2d26"}
_RESULT_COLOURS = {"success": "#31a354", "failure": "#de2d26", "undecided": "#969696"}
# fixed colours for the kitchen's info actions, so every figure agrees
_ACTION_COLOURS = {"pierce": "#1f77b4", "split": "#ff7f0e", "bend": "#2ca02c", "cut": "#9467bd"}
_OTHER_COLOURS = ("#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
_PROBE_CHANNELS = ("E3.norm", "D1.fz", "D2.tx")  # effort deviation (the paper's Fig. 5), wrist
_KNIFE_PRESSES = {"cut_knife_fork": True, "cut_knife_gripper": False}  # action -> steady
_MAX_BELIEF_COLUMNS = 7
_DPI = 100


# ------------------------------------------------------------------------------ helpers
def _action_colours(actions: Sequence[str]) -> dict[str, str]:
    out, spare = {}, itertools.cycle(_OTHER_COLOURS)
    for a in dict.fromkeys(actions):
        out[a] = _ACTION_COLOURS.get(a) or next(spare)
    return out


def _subspaces(properties: Sequence[str], subspaces) -> list[tuple[int, int]]:
    pairs = SUBSPACES if subspaces is None else subspaces
    out = []
    for pair in pairs:
        try:
            a, b = pair
        except (TypeError, ValueError):
            raise InvalidInputError(f"a subspace is a pair of property names; got {pair!r}"
                                    ) from None
        for name in (a, b):
            if name not in properties:
                raise UnknownNameError("property", name, properties)
        out.append((list(properties).index(a), list(properties).index(b)))
    if not out:
        raise InvalidInputError("give at least one subspace")
    return out


def _ellipse(ax, mean, cov, ij, *, colour, alpha, lw, ls="-", fill=True):
    """The 1-sigma ellipse of a 2-D marginal."""
    from matplotlib.patches import Ellipse

    i, j = ij
    c = np.asarray(cov)[np.ix_([i, j], [i, j])]
    vals, vecs = np.linalg.eigh(0.5 * (c + c.T))
    vals = np.clip(vals, 0.0, None)
    angle = math.degrees(math.atan2(vecs[1, 1], vecs[0, 1]))
    e = Ellipse((mean[i], mean[j]), 2 * math.sqrt(vals[1]), 2 * math.sqrt(vals[0]),
                angle=angle, facecolor=colour if fill else "none", edgecolor=colour,
                alpha=alpha, lw=lw, ls=ls)
    ax.add_patch(e)


def _unit_axes(ax, properties, ij, labels=True):
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(-0.05, 1.05)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    if labels:
        ax.set_xlabel(properties[ij[0]], fontsize=8)
        ax.set_ylabel(properties[ij[1]], fontsize=8)


def _new_figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=_DPI)
    FigureCanvasAgg(fig)  # the Agg canvas: no display, no pyplot state
    return fig


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=_DPI, metadata={"Software": None})


# ------------------------------------------------------------------------------ figures
def _fig_strategies(run: RunDirectory, path: Path) -> str:
    from beliefplan.experiment.results import wilson_interval

    summ = run.summary
    names = list(run.config["strategies"])
    fig = _new_figure(1.6 + 1.5 * len(names), 3.6)
    ax = fig.add_subplot(1, 1, 1)
    shown = [r for r in _RESULTS if r != "undecided"
             or any(summ["strategies"][s].get("undecided_rate", 0) > 0 for s in names)]
    width = 0.8 / len(shown)
    x = np.arange(len(names))
    for k, res in enumerate(shown):
        rates, lo, hi = [], [], []
        for s in names:
            d = summ["strategies"][s]
            rate = float(d.get(f"{res}_rate", 0.0))
            ci = d.get(f"ci95_{res}")
            if ci is None:  # undecided: the summary has no interval; from the counts
                n = _n_trials(d)
                ci = wilson_interval(int(d.get("undecided", 0)), n) if n else (rate, rate)
            rates.append(rate)
            # clipped: a hand-edited summary may hold an interval that misses its rate
            lo.append(max(rate - float(ci[0]), 0.0))
            hi.append(max(float(ci[1]) - rate, 0.0))
        pos = x + (k - (len(shown) - 1) / 2) * width
        bars = ax.bar(pos, 100 * np.array(rates), width, color=_RESULT_COLOURS[res],
                      label=res, yerr=100 * np.array([lo, hi]), capsize=3,
                      edgecolor="black" if res == summ.get("headline") else "none", lw=1.2)
        for b, r in zip(bars, rates, strict=True):
            ax.text(b.get_x() + b.get_width() / 2, 1.5, f"{100 * r:.0f}", ha="center",
                    va="bottom", fontsize=7)
    ax.set_xticks(x, names)
    ax.set_ylim(0, 118)  # room for the legend above 100 %
    ax.set_yticks(np.arange(0, 101, 20))
    ax.set_ylabel("% of trials")
    ax.legend(fontsize=8, loc="upper center", ncol=len(shown), frameon=False)
    n = summ.get("trials", run.config["trials"])
    ax.set_title(f"{run.config['task']}: {n} trials per strategy, within "
                 f"{summ['max_steps']} steps", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    head = summ.get("headline", "success")
    return (f"Strategy comparison (cf. Table III): success, failure"
            f"{', undecided' if 'undecided' in shown else ''} per strategy with Wilson 95 % "
            f"intervals; the headline ({head} rate) bars are outlined.")


def _fig_action_shares(run: RunDirectory, path: Path) -> str:
    names = list(run.config["strategies"])
    summ = run.summary
    fig = _new_figure(0.6 + 2.6 * len(names), 3.4)
    axes = fig.subplots(1, len(names), sharey=True, squeeze=False)[0]
    for ax, s in zip(axes, names, strict=True):
        steps = summ["strategies"][s]["steps"]
        x = np.arange(1, len(steps) + 1)
        bottom = np.zeros(len(steps))
        for kd in _KINDS:
            v = 100 * np.array([float(d[kd]) for d in steps])
            ax.bar(x, v, 0.75, bottom=bottom, color=_KIND_COLOURS[kd], label=kd)
            bottom += v
        ax.set_title(s, fontsize=9)
        ax.set_xticks(x)
        ax.set_xlabel("step", fontsize=8)
        ax.set_ylim(0, 100)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("% of trials")
    handles = axes[0].containers[:len(_KINDS)]
    fig.legend(handles, ["info-gathering", "best task action", "other task action"],
               fontsize=7, loc="lower center", ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))  # room for the legend below
    _save(fig, path)
    return ("Action shares per step (cf. Figs. 10 and 11): the share of trials still gathering "
            "information, done with the best task action for the object's true category, or "
            "done with another (cumulative).")


def _pick_trials(run: RunDirectory, n: int = 2) -> list:
    """The trials the belief figure shows: most probes first, distinct categories.

    From greedy's trials when the run has them (the paper's planner), else the first
    strategy's; ties go to the lower trial number.
    """
    if not run.records:
        return []
    names = list(run.config["strategies"])
    first = "greedy" if "greedy" in names else names[0]
    pool = [r for r in run.records if r.strategy == first] or list(run.records)
    ranked = sorted(pool, key=lambda r: (-r.kinds.count("info"), r.index))
    out = [ranked[0]]
    for r in ranked[1:]:
        if len(out) == n:
            break
        if r.category not in {o.category for o in out} and "info" in r.kinds:
            out.append(r)
    return out


def _belief_panels(rec) -> list[tuple]:
    """(title, weights, means, covs, observation or None) per belief worth drawing: the
    prior, then the belief after each info action."""
    panels = [("prior", *_belief_arrays(rec.beliefs[0]), None)]
    for s, kind in enumerate(rec.kinds):
        if kind == "info":
            obs = rec.observations[s] if s < len(rec.observations) else None
            panels.append((f"after {rec.actions[s]}", *_belief_arrays(rec.beliefs[s + 1]),
                           obs))
    return panels[:_MAX_BELIEF_COLUMNS]


def _belief_arrays(b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.asarray(b.weights, float), np.asarray(b.means, float),
            np.asarray(b.covs, float))


def _fig_belief_evolution(run: RunDirectory, path: Path, pairs) -> str:
    props = run.config["properties"]
    comps = run.components
    colours = _action_colours(comps["actions"])
    trials = _pick_trials(run)
    rows = [(f"{r.strategy} #{r.index}: {r.category}, {r.subgoal}", _belief_panels(r))
            for r in trials if r.beliefs]
    if not rows:  # no record yet (or records without beliefs): the prior alone
        rows = [("prior", [("prior", comps["weights"], comps["means"], comps["covs"], None)])]
    ncols = max(len(panels) for _, panels in rows)
    nrows = len(rows) * len(pairs)
    fig = _new_figure(0.6 + 2.3 * ncols, 0.4 + 2.4 * nrows)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for t, (label, panels) in enumerate(rows):
        for q, ij in enumerate(pairs):
            row = t * len(pairs) + q
            for c in range(ncols):
                ax = axes[row, c]
                if c >= len(panels):
                    ax.set_visible(False)
                    continue
                title, w, means, covs, obs = panels[c]
                top = max(float(w.max()), 1e-12)
                for kk in np.argsort(w, kind="stable"):  # the heaviest drawn last, on top
                    if w[kk] < 1e-3 * top:
                        continue
                    rel = float(w[kk] / top)
                    _ellipse(ax, means[kk], covs[kk], ij, colour=colours[comps["actions"][kk]],
                             alpha=0.08 + 0.5 * rel, lw=0.4 + 1.2 * rel)
                m = w @ means / max(float(w.sum()), 1e-300)
                ax.plot(m[ij[0]], m[ij[1]], "k+", ms=8, mew=1.5)
                if obs is not None:
                    om = np.asarray(obs.mean, float)
                    _ellipse(ax, om, obs.cov, ij, colour="black", alpha=0.9, lw=1.0,
                             ls="--", fill=False)
                    ax.plot(om[ij[0]], om[ij[1]], "k*", ms=7)
                _unit_axes(ax, props, ij, labels=(c == 0))
                if c > 0:
                    ax.set_xlabel(props[ij[0]], fontsize=7)
                if q == 0:
                    ax.set_title(title, fontsize=8)
            if q == 0:
                axes[row, 0].annotate(label, (0, 1.0), xycoords="axes fraction",
                                      xytext=(0, 14), textcoords="offset points", fontsize=8,
                                      fontweight="bold", va="bottom")
    fig.tight_layout()
    _save(fig, path)
    if not trials:
        return ("Belief evolution (cf. Fig. 8): no trial has completed; the prior belief "
                "alone.")
    which = "; ".join(f"{r.strategy} trial {r.index} ({r.category}, {r.subgoal}: "
                      f"{', '.join(r.actions)})" for r in trials)
    return (f"Belief evolution (cf. Fig. 8) of {which}: each component's 1-sigma ellipse, "
            f"shaded by its weight and coloured by its category's action, + the mixture mean, "
            f"dashed the observation just integrated.")


def _fig_categories(run: RunDirectory, path: Path, pairs) -> str:
    from matplotlib.patches import Patch

    props = run.config["properties"]
    comps = run.components
    colours = _action_colours(comps["actions"])
    acts = list(colours)
    # one column per info action, as the paper's Fig. 7 shows one action's categories
    fig = _new_figure(0.6 + 2.5 * len(acts), 0.6 + 2.5 * len(pairs))
    axes = fig.subplots(len(pairs), len(acts), squeeze=False)
    for r, ij in enumerate(pairs):
        for c, act in enumerate(acts):
            ax = axes[r, c]
            for kk in (i for i, a in enumerate(comps["actions"]) if a == act):
                m = comps["means"][kk]
                _ellipse(ax, m, comps["covs"][kk], ij, colour=colours[act], alpha=0.35, lw=1.0)
                ax.plot(m[ij[0]], m[ij[1]], "o", color=colours[act], ms=3)
                ax.annotate(str(kk), (m[ij[0]], m[ij[1]]), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
            _unit_axes(ax, props, ij)
            if r == 0:
                n = comps["actions"].count(act)
                ax.set_title(f"{act}: {n} categor{'y' if n == 1 else 'ies'}", fontsize=8)
    k = len(comps["actions"])
    fig.legend(handles=[Patch(color=col, alpha=0.6, label=a) for a, col in colours.items()],
               fontsize=7, loc="lower center", ncol=len(acts), frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    _save(fig, path)
    per = ", ".join(f"{a} {comps['actions'].count(a)}" for a in acts)
    return (f"Haptic categories (cf. Fig. 7): the {k} prior components' means (numbered) and "
            f"1-sigma ellipses, one column per info action whose estimates they came from "
            f"({per}).")


def line_spectrum(x, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """The one-sided power spectrum the spectral features integrate, 0..16 Hz.

    The same conventions as :func:`beliefplan.perception.features.spectral_features`: the mean
    removed, a periodic Hann window, zero padding until four DFT lines fall below 0.5 Hz,
    powers scaled so that their 0..Nyquist sum is the windowed variance. Summing the lines
    of a bin gives ``10 ** feature - EPS`` of that bin.

    Parameters
    ----------
    x : array_like, shape (T,)
    rate : float
        Hz.

    Returns
    -------
    freqs : numpy.ndarray, shape (L,)
        Hz, up to :data:`beliefplan.perception.features.F_MAX`.
    power : numpy.ndarray, shape (L,)
        Line powers, in the channel's units squared.
    """
    from scipy import fft as sp_fft
    from scipy.signal import windows

    from beliefplan.perception.features import F_LO, F_MAX, spectral_features

    x = np.asarray(x, dtype=float)
    spectral_features(x, rate)  # the same checks (finite, non-empty, positive rate)
    n = x.size
    x = x - x.mean()
    w = windows.hann(n, sym=False)
    s2 = float(np.sum(w**2))
    n_fft = sp_fft.next_fast_len(max(n, math.ceil(4 * rate / F_LO)), real=True)
    spec = sp_fft.rfft(x * w, n=n_fft)
    freqs = sp_fft.rfftfreq(n_fft, d=1.0 / rate)
    keep = int(np.searchsorted(freqs, F_MAX, side="right"))
    scale = np.full(keep, 2.0 / (n_fft * s2))
    scale[0] /= 2.0
    if n_fft % 2 == 0 and keep == freqs.size:
        scale[-1] /= 2.0
    return freqs[:keep], np.abs(spec[:keep]) ** 2 * scale


def _probe_choice(run: RunDirectory) -> tuple[str, str]:
    """(category, info action) of the probe figure: the belief figure's first trial."""
    from beliefplan.sim import INFO_ACTIONS

    cats = run.catalog.names()
    trials = _pick_trials(run, 1)
    cat = trials[0].category if trials else None
    if cat not in cats:
        cat = next((r.category for r in run.records if r.category in cats), "tomato")
    action = None
    if trials:
        action = next((a for a, kd in zip(trials[0].actions, trials[0].kinds,
                                          strict=True) if kd == "info" and a in INFO_ACTIONS),
                      None)
    if action is None:
        known = [a for a in run.components["actions"] if a in INFO_ACTIONS]
        action = "split" if "split" in known or not known else known[0]
    return cat, action


def _fig_probe(run: RunDirectory, path: Path, kitchen) -> str:
    from beliefplan.perception.features import BIN_EDGES, FEATURE_NAMES, recording_features

    cat, action = _probe_choice(run)
    seed = int(run.config["seed"])
    obj_ss, probe_ss = np.random.SeedSequence([seed, 5]).spawn(2)
    obj = kitchen.sample_object(cat, rng=np.random.default_rng(obj_ss))
    rec = kitchen.probe(obj, action, rng=np.random.default_rng(probe_ss))
    arm = "right" if any(ch.startswith("right.") for ch in rec.channels) else "left"
    chans = [f"{arm}.{c}" for c in _PROBE_CHANNELS if f"{arm}.{c}" in rec.channels]
    feats = recording_features(rec, chans)  # (C, 9)
    t = np.arange(rec.data.shape[0]) / rec.rate
    fig = _new_figure(11.0, 1.0 + 2.0 * len(chans))
    axes = fig.subplots(len(chans), 3, squeeze=False,
                        gridspec_kw={"width_ratios": [1.3, 1.2, 1.0]})
    for r, ch in enumerate(chans):
        x = rec.data[:, rec.channels.index(ch)]
        ax = axes[r, 0]
        ax.plot(t, x, lw=0.8, color="#1f77b4")
        ax.set_ylabel(ch, fontsize=8)
        ax.tick_params(labelsize=7)
        f, pw = line_spectrum(x, rec.rate)
        ax = axes[r, 1]
        ax.semilogy(f[1:], np.maximum(pw[1:], 1e-16), lw=0.8, color="#ff7f0e")
        for e in BIN_EDGES[1:-1]:
            ax.axvline(e, color="grey", lw=0.6, ls=":")
        ax.set_xlim(0, BIN_EDGES[-1])
        ax.tick_params(labelsize=7)
        ax = axes[r, 2]
        ax.bar(np.arange(len(FEATURE_NAMES)), feats[r],
               color=["#2ca02c"] * 5 + ["#98df8a"] * 4)
        ax.set_xticks(np.arange(len(FEATURE_NAMES)), [str(i + 1) for i in range(9)])
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("time, s", fontsize=8)
    axes[-1, 1].set_xlabel("frequency, Hz (dotted: log-bin edges)", fontsize=8)
    axes[-1, 2].set_xlabel("feature (1-5 log bins, 6-9 cumulative)", fontsize=8)
    axes[0, 0].set_title("signal", fontsize=9)
    axes[0, 1].set_title("power spectrum (line power)", fontsize=9)
    axes[0, 2].set_title("log10 band power", fontsize=9)
    fig.suptitle(f"{action} on a {cat} (a fresh kitchen with seed {run.kitchen_seed}; object "
                 f"and noise from run seed {seed})", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    return (f"One probe (cf. Fig. 5): {action} on a {cat} in a fresh kitchen (seed "
            f"{run.kitchen_seed}, the trials' own); "
            f"{', '.join(chans)}: the signal, its power spectrum and its 9 spectral histogram "
            f"features.")


def _kitchen_choice(run: RunDirectory) -> tuple[str, str, object]:
    """(category, knife press action, its trial or None) of the snapshot: the first trial
    that pressed a knife, else the first trial's object under ``cut_knife_fork``."""
    cats = run.catalog.names()
    for r in run.records:
        if not r.actions:
            continue
        act = r.actions[-1]
        if act in _KNIFE_PRESSES and r.kinds[-1] != "info" and r.category in cats:
            return r.category, act, r
    cat = next((r.category for r in run.records if r.category in cats), "tomato")
    return cat, "cut_knife_fork", None


def _fig_kitchen(run: RunDirectory, path: Path, kitchen) -> str:
    from matplotlib.image import imsave

    from beliefplan.sim.render import knife_press_snapshot

    cat, action, trial = _kitchen_choice(run)
    seed = int(run.config["seed"])
    obj = kitchen.sample_object(cat, rng=np.random.default_rng(
        np.random.SeedSequence([seed, 6])))
    img = knife_press_snapshot(kitchen, obj, steady=_KNIFE_PRESSES[action], phase=0.5)
    imsave(path, img, metadata={"Software": None})
    how = "a fork pins it, " if _KNIFE_PRESSES[action] else ""
    src = (f"as in {trial.strategy} trial {trial.index}" if trial is not None
           else "no trial of this run pressed a knife")
    return (f"The kitchen during the task action {action} on a {cat} ({src}): {how}the knife "
            f"halfway down (PyBullet TinyRenderer, headless).")


