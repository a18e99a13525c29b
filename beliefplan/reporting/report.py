"""Figures and a Markdown report of a run directory (``beliefplan report DIR``).

A run directory (written by ``beliefplan run``) holds ``config.json`` (the configuration,
versions, the prior's haptic categories), ``trials.jsonl`` (one checksummed record per
completed trial, with its actions, observations and beliefs) and, once the run completed,
``summary.json`` (:meth:`~beliefplan.experiment.results.TaskResult.to_dict`). :func:`load_run`
reads and checks one; :func:`write_report` renders, with matplotlib's Agg backend (no display):

==========================  =====================================================================
``strategies.png``          success / failure / undecided rate per strategy with Wilson 95 %
                            intervals (the paper's Table III as bars)
``action_shares.png``       per strategy and step, the share of trials gathering information,
                            done with the best task action, done with another (Figs. 10, 11)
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

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from beliefplan.errors import InvalidInputError
from beliefplan.reporting.plots import (
    FIGURES,
    SUBSPACES,
    _fig_action_shares,
    _fig_belief_evolution,
    _fig_categories,
    _fig_kitchen,
    _fig_probe,
    _fig_strategies,
    _subspaces,
    line_spectrum,
)
from beliefplan.reporting.run import RunDirectory, _n_trials, load_run

__all__ = [
    "FIGURES",
    "SUBSPACES",
    "Report",
    "RunDirectory",
    "line_spectrum",
    "load_run",
    "write_report",
]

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
