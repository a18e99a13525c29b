"""Figures and a Markdown report of a run directory (``beliefplan report DIR``).

A run directory (written by ``beliefplan run``) holds ``config.json`` (the configuration,
versions, the prior's haptic categories), ``trials.jsonl`` (one checksummed record per
completed trial, with its actions, observations and beliefs) and, once the run completed,
``summary.json`` (:meth:`~beliefplan.experiment.results.TaskResult.to_dict`). :func:`load_run`
reads and checks one; :func:`write_report` renders, with matplotlib's Agg backend (no display):

==========================  =====================================================================
``strategies.png``          success / failure / undecided rate per strategy with Wilson 95 %
                            intervals (the paper's Fig. 11)
``action_shares.png``       per strategy and step, the share of trials gathering information,
                            done with the best task action, done with another (Fig. 10)
``belief_evolution.png``    the mixture belief of one or two trials after every probe, in two
                            property subspaces, each component's 1-sigma ellipse shaded by its
                            weight (Fig. 8)
``categories.png``          the haptic categories (the prior's components) in the same
                            subspaces, one column per info action they were found for (Fig. 7)
``probe_spectrum.png``      one probe re-run in a fresh kitchen: a few haptic channels, their
                            power spectra and the spectral histogram features (Fig. 5)
``kitchen.png``             the kitchen during a knife press (TinyRenderer, headless)
==========================  =====================================================================

and ``report.md``, which links them with one-line captions under a table of the summary.
Everything is seeded by the run's seed: the same directory gives byte-identical files.
The reading builds on :mod:`beliefplan.experiment.rundir` (its errors are
:class:`RunDirError`, naming the file and the field or line) and adds the checks the figures need.

A run that was interrupted has no ``summary.json``; its figures use the records present (the
summary is recomputed from them) and the report says so. A damaged last line of
``trials.jsonl`` (a write cut short) is left out with a note; a damaged line before it is an
error, as is anything that does not follow the format.
"""

from __future__ import annotations

import itertools
import json
import math
import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.rundir import (
    CONFIG_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    RunDirError,
    read_config,
    read_seeds,
    read_trial_lines,
    seed_dir,
)
from beliefplan.properties import PROPERTIES

__all__ = [
    "FIGURES",
    "SUBSPACES",
    "Report",
    "RunDirectory",
    "line_spectrum",
    "load_run",
    "write_report",
]

#: Figure files written, in report order.
FIGURES = ("strategies", "action_shares", "belief_evolution", "categories", "probe_spectrum",
           "kitchen")
#: Property pairs of the belief and category figures (the paper's Fig. 8 shows two).
SUBSPACES = (("hardness", "plasticity"), ("elasticity", "adhesiveness"))

_COMPONENT_KEYS = ("means", "covs", "weights", "actions")
_RESULTS = ("success", "failure", "undecided")
_KINDS = ("info", "best", "other")
_KIND_COLOURS = {"info": "#9ecae1", "best": "#31a354", "other": "#de2d26"}
_RESULT_COLOURS = {"success": "#31a354", "failure": "#de2d26", "undecided": "#969696"}
# fixed colours for the kitchen's info actions, so every figure agrees
_ACTION_COLOURS = {"pierce": "#1f77b4", "split": "#ff7f0e", "bend": "#2ca02c", "cut": "#9467bd"}
_OTHER_COLOURS = ("#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
_PROBE_CHANNELS = ("E3.norm", "D1.fz", "D2.tx")  # effort deviation (the paper's Fig. 5), wrist
_KNIFE_PRESSES = {"cut_knife_fork": True, "cut_knife_gripper": False}  # action -> steady
_MAX_BELIEF_COLUMNS = 7
_DPI = 100


# ------------------------------------------------------------------------------ reading
@dataclass(frozen=True)
class RunDirectory:
    """A checked run directory.

    Attributes
    ----------
    path : pathlib.Path
    config : dict
        ``config.json``.
    records : tuple of TrialRecord
        The intact records of ``trials.jsonl``, in file order (with their ``observations``
        and ``beliefs``).
    summary : dict
        ``summary.json``, or (``complete`` False) the same summary recomputed from the
        records present.
    complete : bool
        Whether ``summary.json`` exists.
    notes : tuple of str
        What the reader left out or recomputed.
    """

    path: Path
    config: dict
    records: tuple
    summary: dict
    complete: bool
    notes: tuple = ()

    @property
    def components(self) -> dict[str, np.ndarray | tuple]:
        """The prior's components: ``means`` (K, 6), ``covs`` (K, 6, 6), ``weights`` (K,),
        ``actions`` (tuple of K str)."""
        comp = self.config["components"]
        return {"means": np.asarray(comp["means"], float),
                "covs": np.asarray(comp["covs"], float),
                "weights": np.asarray(comp["weights"], float),
                "actions": tuple(comp["actions"])}

    @property
    def catalog(self):
        """The food catalog the trials ran in: a user's (``options.catalog``) or the
        built-in one."""
        from beliefplan.sim.food.catalogs import Catalog

        raw = self.config.get("options", {}).get("catalog")
        return Catalog.builtin() if raw is None else Catalog.from_dict(
            raw, source=f"{self.path / 'config.json'} options.catalog")

    @property
    def robot(self):
        """The robot the trials sensed with (``options.robot``; default: the Panda)."""
        from beliefplan.sim.robots import Robot

        return Robot.from_dict(self.config.get("options", {}).get("robot"))

    @property
    def kitchen_seed(self) -> int:
        """The seed of the kitchen the trials ran in (the data set's), else the run seed."""
        seed = self.config.get("options", {}).get("kitchen_seed")
        return int(seed) if _is_int(seed) and seed >= 0 else int(self.config["seed"])


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _array(value, shape: tuple, file: Path, field_: str) -> np.ndarray:
    """A finite float array of the given shape (None in ``shape`` matches any length)."""
    want = "(" + ", ".join("K" if s is None else str(s) for s in shape) + ")"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RunDirError(str(file), field_, f"must be an array of numbers of shape {want}"
                          ) from None
    if arr.ndim != len(shape) or any(s is not None and s != a
                                     for s, a in zip(shape, arr.shape, strict=True)):
        raise RunDirError(str(file), field_, f"must have shape {want}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RunDirError(str(file), field_, "holds NaN or inf")
    return arr


def _check_config(cfg: dict, file: Path) -> int:
    """What the figures need of config.json beyond its keys; returns K, the components."""
    for key, low in (("seed", 0), ("trials", 1), ("max_steps", 1)):
        if not _is_int(cfg[key]) or cfg[key] < low:
            raise RunDirError(str(file), key, f"must be an integer >= {low}; got {cfg[key]!r}")
    if not isinstance(cfg["task"], str):
        raise RunDirError(str(file), "task", f"must be a string; got {cfg['task']!r}")
    strategies = cfg["strategies"]
    if (not isinstance(strategies, list) or not strategies
            or not all(isinstance(s, str) and s for s in strategies)
            or len(set(strategies)) != len(strategies)):
        raise RunDirError(str(file), "strategies", f"must be a non-empty list of distinct "
                          f"names; got {strategies!r}")
    props = cfg["properties"]
    if not isinstance(props, list) or len(props) != len(PROPERTIES) or not all(
            isinstance(s, str) for s in props):
        raise RunDirError(str(file), "properties", f"must list the {len(PROPERTIES)} "
                          f"property names; got {props!r}")
    comp = cfg["components"]
    if not isinstance(comp, dict):
        raise RunDirError(str(file), "components", "must be an object with "
                          f"{', '.join(_COMPONENT_KEYS)}")
    for key in _COMPONENT_KEYS:
        if key not in comp:
            raise RunDirError(str(file), f"components.{key}", "missing")
    means = _array(comp["means"], (None, 6), file, "components.means")
    k = means.shape[0]
    if k == 0:
        raise RunDirError(str(file), "components.means", "is empty")
    _array(comp["covs"], (k, 6, 6), file, "components.covs")
    _array(comp["weights"], (k,), file, "components.weights")
    acts = comp["actions"]
    if not isinstance(acts, list) or len(acts) != k or not all(isinstance(a, str)
                                                              for a in acts):
        raise RunDirError(str(file), "components.actions", f"must list {k} action names (one "
                          f"per component); got {acts!r}")
    return k


def _check_record(rec, cfg: dict, k: int, file: Path, line: int) -> None:
    """What the figures need of a verified record: known names, K components."""
    def fail(message: str):
        raise RunDirError(str(file), line, message)

    if rec.strategy not in cfg["strategies"]:
        fail(f"strategy {rec.strategy!r} is not one of config.json's strategies "
             f"({', '.join(cfg['strategies'])})")
    # a trial that stopped without acting (mc's no_act_value) may hold no action at all
    if (not rec.actions and rec.result == "success") or len(rec.actions) > cfg["max_steps"]:
        fail(f"a trial takes 0 (if it did not succeed) to max_steps = {cfg['max_steps']} "
             f"actions; this one {len(rec.actions)}")
    bad = [kd for kd in rec.kinds if kd not in _KINDS]
    if bad:
        fail(f"kinds must be {', '.join(_KINDS)}; got {bad[0]!r}")
    if rec.result not in _RESULTS:
        fail(f"result must be one of {', '.join(_RESULTS)}; got {rec.result!r}")
    for s, b in enumerate(rec.beliefs):
        if b.weights.shape[0] != k:
            fail(f"beliefs[{s}] has {b.weights.shape[0]} components; config.json has {k}")
        if not (np.all(np.isfinite(b.weights)) and np.all(np.isfinite(b.means))
                and np.all(np.isfinite(b.covs))):
            fail(f"beliefs[{s}] holds NaN or inf")


def _read_records(root: Path, cfg: dict, k: int) -> tuple[list, list[str]]:
    file = root / TRIALS_FILE
    if not file.exists():
        return [], [f"{TRIALS_FILE} is missing: no trial has completed"]
    got = read_trial_lines(root)
    records = got.records
    # a damaged last line (a write cut short) is left out by the reader, as data
    notes = [] if got.dropped is None else [
        f"{got.dropped}; left out (a write cut short, e.g. by an interruption; a resumed run "
        "redoes that trial)"]
    for n, rec in enumerate(records, 1):  # a dropped line can only be the last
        _check_record(rec, cfg, k, file, n)
    return records, notes


def _recomputed_summary(cfg: dict, records: list) -> dict:
    """TaskResult.to_dict() of the records present (a run without summary.json)."""
    from beliefplan.experiment.results import TaskResult

    spec = cfg.get("options", {}).get("task_spec")
    spec = spec if isinstance(spec, dict) else {}
    headline = spec.get("headline") if spec.get("headline") in ("success", "failure") \
        else "success"
    no_act = spec.get("no_task_action") if spec.get("no_task_action") in (
        "failure", "undecided") else "failure"
    by = {s: [] for s in cfg["strategies"]}
    for r in sorted(records, key=lambda r: r.index):
        by[r.strategy].append(r)
    table = cfg.get("reward_table")
    order = table.get("subgoals") if isinstance(table, dict) else None
    seen = list(dict.fromkeys(r.subgoal for r in records))
    if isinstance(order, list):
        seen = [s for s in order if s in seen] + [s for s in seen if s not in order]
    rewards = cfg.get("rewards")
    result = TaskResult(task=cfg["task"], seed=cfg["seed"], trials=cfg["trials"],
                        max_steps=cfg["max_steps"], headline=headline, no_task_action=no_act,
                        strategies=tuple(cfg["strategies"]),
                        records={s: tuple(v) for s, v in by.items()}, subgoals=tuple(seen),
                        rewards=rewards if isinstance(rewards, str) else "expert")
    return result.to_dict()


def _check_summary(summary, cfg: dict, file: Path) -> None:
    if not isinstance(summary, dict):
        raise RunDirError(str(file), None, "must hold a JSON object")
    for key in ("strategies", "headline", "max_steps"):
        if key not in summary:
            raise RunDirError(str(file), key, "missing")
    strat = summary["strategies"]
    if not isinstance(strat, dict):
        raise RunDirError(str(file), "strategies", "must map names to summaries")
    for s in cfg["strategies"]:
        if not isinstance(strat.get(s), dict):
            raise RunDirError(str(file), f"strategies.{s}", "missing (config.json runs it)")
        for key in ("success_rate", "failure_rate", "ci95", "steps"):
            if key not in strat[s]:
                raise RunDirError(str(file), f"strategies.{s}.{key}", "missing")
        d = strat[s]
        for key in ("success_rate", "failure_rate", "undecided_rate", "best_rate",
                    "mean_steps"):
            if key in d and not (isinstance(d[key], numbers.Real) and math.isfinite(d[key])):
                raise RunDirError(str(file), f"strategies.{s}.{key}", f"must be a number; got "
                                  f"{d[key]!r}")
        for key in ("successes", "failures", "undecided"):
            if key in d and not (_is_int(d[key]) and d[key] >= 0):
                raise RunDirError(str(file), f"strategies.{s}.{key}", f"must be a count; got "
                                  f"{d[key]!r}")
        for key in ("ci95", "ci95_success", "ci95_failure"):
            ci = d.get(key, [0.0, 1.0])
            if not (isinstance(ci, list) and len(ci) == 2
                    and all(isinstance(v, numbers.Real) and math.isfinite(v) for v in ci)):
                raise RunDirError(str(file), f"strategies.{s}.{key}", f"must be [low, high]; "
                                  f"got {ci!r}")
        steps = d["steps"]
        if not isinstance(steps, list) or not all(
                isinstance(d, dict) and all(isinstance(d.get(kd), numbers.Real)
                                            for kd in _KINDS) for d in steps):
            raise RunDirError(str(file), f"strategies.{s}.steps",
                              "must be a list of {info, best, other} shares")


def load_run(path: str | Path) -> RunDirectory:
    """Read and check a run directory (with :mod:`beliefplan.experiment.rundir`'s readers).

    Parameters
    ----------
    path : str or path
        The directory ``beliefplan run`` wrote.

    Returns
    -------
    RunDirectory

    Raises
    ------
    RunDirError
        When ``path`` is not a directory, lacks ``config.json``, holds invalid JSON (the
        message names the line), lacks a key of the format, has a field of the wrong shape,
        a record that does not belong to the run, or a damaged ``trials.jsonl`` line before
        its last. The message names the file and the field or line.
    """
    root = Path(path)
    seeds = read_seeds(root)
    if seeds is not None and not (root / CONFIG_FILE).exists():
        raise RunDirError(str(root), None, f"is a multi-seed run (seeds {seeds}); report one "
                          f"seed's run directory inside it, e.g. {seed_dir(root, seeds[0])}")
    cfg = read_config(root)
    k = _check_config(cfg, root / CONFIG_FILE)
    records, notes = _read_records(root, cfg, k)
    file = root / SUMMARY_FILE
    if file.exists():
        try:
            summary = json.loads(file.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise RunDirError(str(file), None, f"cannot be read ({exc})") from None
        except json.JSONDecodeError as exc:
            raise RunDirError(str(file), None, f"is not valid JSON ({exc})") from None
        _check_summary(summary, cfg, file)
        complete = True
    else:
        summary = _recomputed_summary(cfg, records)
        complete = False
        notes.append(f"no {SUMMARY_FILE}: the run has not completed; the summary is "
                     f"recomputed from the {len(records)} records present")
    return RunDirectory(root, cfg, tuple(records), summary, complete, tuple(notes))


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
    return (f"Strategy comparison (cf. Fig. 11): success, failure"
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
    return ("Action shares per step (cf. Fig. 10): the share of trials still gathering "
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


# ------------------------------------------------------------------------------- report
@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    path : pathlib.Path
        ``report.md``.
    figures : dict of str to pathlib.Path
        Per figure name (:data:`FIGURES`), its PNG.
    notes : tuple of str
        What the reader left out or recomputed (also in the report).
    seconds : float
        Wall time of the rendering.
    """

    path: Path
    figures: dict = field(default_factory=dict)
    notes: tuple = ()
    seconds: float = 0.0


def _n_trials(d: Mapping) -> int:
    """Trials of one strategy's summary (its counts)."""
    return int(d.get("successes", 0)) + int(d.get("failures", 0)) + int(d.get("undecided", 0))


def _pct(x) -> str:
    return f"{100 * float(x):.1f} %"


def _summary_table(run: RunDirectory) -> list[str]:
    summ = run.summary
    head = summ.get("headline", "success")
    lines = [f"| strategy | success | failure | undecided | 95 % CI of {head} rate | "
             "best task action | mean steps |",
             "|---|---|---|---|---|---|---|"]
    for s in run.config["strategies"]:
        d = summ["strategies"][s]
        ci = d.get("ci95", [0.0, 1.0])
        n = _n_trials(d)

        def cell(count_key, rate_key, d=d, n=n):
            if count_key in d:
                return f"{d[count_key]}/{n} ({_pct(d[rate_key])})"
            return _pct(d.get(rate_key, 0.0))

        best = _pct(d["best_rate"]) if "best_rate" in d else "-"
        steps = f"{float(d['mean_steps']):.2f}" if "mean_steps" in d else "-"
        lines.append(f"| {s} | {cell('successes', 'success_rate')} | "
                     f"{cell('failures', 'failure_rate')} | "
                     f"{cell('undecided', 'undecided_rate')} | "
                     f"[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}] | {best} | {steps} |")
    return lines


def _markdown(run: RunDirectory, captions: dict[str, str], files: dict[str, Path]) -> str:
    cfg = run.config
    lines = [f"# Run report: {cfg['task']}", ""]
    info = [f"task `{cfg['task']}`", f"seed {cfg['seed']}",
            f"{cfg['trials']} trials per strategy", f"at most {cfg['max_steps']} steps",
            f"strategies {', '.join(cfg['strategies'])}"]
    if isinstance(cfg.get("rewards"), str):
        info.append(f"reward table `{cfg['rewards']}`")
    if isinstance(cfg.get("created"), str):
        info.append(f"created {cfg['created']}")
    lines.append("; ".join(info) + ".")
    versions = cfg.get("versions")
    if isinstance(versions, dict) and versions:
        lines.append("Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".")
    n_rec = len(run.records)
    expected = cfg["trials"] * len(cfg["strategies"])
    lines.append(f"Records: {n_rec} of {expected} trials"
                 f"{'' if run.complete else ' (the run has not completed)'}.")
    lines.append("")
    if run.notes:
        lines += ["Notes:", ""] + [f"- {n}" for n in run.notes] + [""]
    lines += ["## Summary", ""] + _summary_table(run) + [""]
    lines += ["## Figures", ""]
    for name in FIGURES:
        if name in files:
            lines += [f"![{name}]({files[name].name})", "", captions[name], ""]
    return "\n".join(lines)


def write_report(run_dir: str | Path, out: str | Path | None = None, *,
                 subspaces: Sequence[tuple[str, str]] | None = None) -> Report:
    """Render the figures of a run directory and a Markdown report linking them.

    Parameters
    ----------
    run_dir : str or path
        A run directory (see :func:`load_run`).
    out : str or path, optional
        Where to write (created if needed; existing files of the same names are replaced).
        Default ``run_dir/report``.
    subspaces : sequence of (str, str), optional
        Property pairs of the belief and category figures. Default :data:`SUBSPACES`.

    Returns
    -------
    Report

    Raises
    ------
    RunDirError
        If ``run_dir`` is not a valid run directory (see :func:`load_run`).
    UnknownNameError
        For a subspace naming an unknown property.
    InvalidInputError
        If ``out`` cannot be written.

    Notes
    -----
    The probe and the snapshot run in one fresh kitchen with the trials' kitchen seed
    (``options.kitchen_seed``, the data set's; else the run seed); the probe's object and
    noise come from ``SeedSequence([seed, 5])``, the snapshot's object from
    ``SeedSequence([seed, 6])`` with the run's ``seed``. A few seconds on one core.
    """
    start = time.perf_counter()
    run = load_run(run_dir)
    pairs = _subspaces(run.config["properties"], subspaces)
    target = Path(out) if out is not None else run.path / "report"
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"cannot create the report directory {target}: {exc}") from None
    files = {name: target / f"{name}.png" for name in FIGURES}
    captions = {}
    try:
        captions["strategies"] = _fig_strategies(run, files["strategies"])
        captions["action_shares"] = _fig_action_shares(run, files["action_shares"])
        captions["belief_evolution"] = _fig_belief_evolution(run, files["belief_evolution"],
                                                             pairs)
        captions["categories"] = _fig_categories(run, files["categories"], pairs)
        from beliefplan.sim import Kitchen

        with Kitchen(seed=run.kitchen_seed, catalog=run.catalog, robot=run.robot) as kitchen:
            captions["probe_spectrum"] = _fig_probe(run, files["probe_spectrum"], kitchen)
            captions["kitchen"] = _fig_kitchen(run, files["kitchen"], kitchen)
        md = target / "report.md"
        md.write_text(_markdown(run, captions, files), encoding="utf-8")
    except OSError as exc:
        raise InvalidInputError(f"cannot write the report to {target}: {exc}") from None
    return Report(md, files, run.notes, time.perf_counter() - start)
