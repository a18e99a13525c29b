"""What a run produces: the task's result over all its trials, printed as the paper's tables.

The per-trial records it tallies (:class:`TrialRecord` and its summaries) are in
:mod:`beliefplan.experiment.trial_record`, and the statistics in
:mod:`beliefplan.experiment.statistics`; both are importable from here too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from beliefplan.errors import (
    InvalidInputError,
    UnknownNameError,
)
from beliefplan.experiment.statistics import mcnemar_p, wilson_interval
from beliefplan.experiment.trial_record import (
    RESULTS,
    STEP_KINDS,
    BeliefSummary,
    ObservationSummary,
    TrialRecord,
)

# the kitchen's reason for a cut or split an earlier probe already did: counted apart too
from beliefplan.sim.manipulation import BY_PROBE_REASON

__all__ = ["BY_PROBE_REASON", "RESULTS", "STEP_KINDS", "BeliefSummary", "ObservationSummary",
           "TaskResult", "TrialRecord", "mcnemar_p", "wilson_interval"]


@dataclass(frozen=True)
class TaskResult:
    """The trials of a task run, per strategy, and the paper-like tables they make.

    Attributes
    ----------
    task : str
    seed : int
    trials : int
        Trials per strategy.
    max_steps : int
    headline : {"success", "failure"}
        The rate ``ci95`` bounds (the task's headline: salad success, food failure).
    no_task_action : {"failure", "undecided"}
        How a trial without a task action counted.
    strategies : tuple of str
    records : dict of str to tuple of TrialRecord
        Per strategy, its trials in order.
    subgoals : tuple of str
        The task's subgoals, in the reward table's order.
    rewards : str
        The reward table's name.
    seeds : tuple of int
        The run seeds whose trials the result pools (``(seed,)`` for one run).
    oracle : tuple of dict or None
        Per trial (over all seeds, in order), the clairvoyant bound on the same object:
        ``{"seed", "trial", "category", "subgoal", "best", "works"}``, the true category's
        best task actions and those that succeed on a fresh, unprobed copy
        (:mod:`beliefplan.experiment.ceiling`). None when the run did not compute it.
    runs : tuple of TaskResult
        The single-seed results a pooled result was made of (:meth:`pool`); empty for one
        run.
    unseen : tuple of str
        Training categories the run held out of the data, the categories and the table.
    catalog : str or None
        The name of the user's food catalog the run used (None: the built-in one).
    interpolated : tuple of str
        Categories the perceiver was trained on that the planners' reward table has no
        column for: their rewards are interpolated from the table's prototypes (a user
        catalog's new food with the expert table).

    Notes
    -----
    ``steps`` shares are cumulative, as in the paper's Figs. 10 and 11: at step ``s`` a trial
    is ``"info"`` while its ``s``-th action is an info action, and ``"best"`` / ``"other"``
    from the step of its task action on (a best task action for the object's true category
    by the reward table, or another). Every step's shares sum to 1; a trial that never acts
    is ``"info"`` at every step.
    """

    task: str
    seed: int
    trials: int
    max_steps: int
    headline: str
    no_task_action: str
    strategies: tuple
    records: dict
    subgoals: tuple
    rewards: str = "expert"
    seeds: tuple = ()
    oracle: tuple | None = None
    runs: tuple = ()
    unseen: tuple = ()
    catalog: str | None = None
    interpolated: tuple = ()

    def __post_init__(self):
        if not self.seeds:
            object.__setattr__(self, "seeds", (self.seed,))

    @classmethod
    def pool(cls, results) -> TaskResult:
        """The trials of several single-seed runs of one task, pooled.

        Parameters
        ----------
        results : sequence of TaskResult
            Runs of the same task, strategies and settings on different seeds.

        Returns
        -------
        TaskResult
            ``trials`` per strategy is the sum; ``seed`` is the first run's; ``seeds`` and
            ``runs`` keep the parts, so per-seed rates and paired tests stay per seed.
        """
        results = tuple(results)
        if not results:
            raise InvalidInputError("pool needs at least one result")
        if len(results) == 1:
            return results[0]
        first = results[0]
        for r in results[1:]:
            for f in ("task", "strategies", "max_steps", "headline", "no_task_action",
                      "rewards", "unseen", "catalog", "interpolated"):
                if getattr(r, f) != getattr(first, f):
                    raise InvalidInputError(f"cannot pool runs whose {f} differs: "
                                            f"{getattr(first, f)!r} and {getattr(r, f)!r}")
        seeds = tuple(s for r in results for s in r.seeds)
        if len(set(seeds)) != len(seeds):
            raise InvalidInputError(f"cannot pool runs of one seed twice: {seeds}")
        oracle = (None if any(r.oracle is None for r in results)
                  else tuple(row for r in results for row in r.oracle))
        records = {s: tuple(rec for r in results for rec in r.records[s])
                   for s in first.strategies}
        return cls(task=first.task, seed=first.seed, trials=sum(r.trials for r in results),
                   max_steps=first.max_steps, headline=first.headline,
                   no_task_action=first.no_task_action, strategies=first.strategies,
                   records=records, subgoals=first.subgoals, rewards=first.rewards,
                   seeds=seeds, oracle=oracle,
                   runs=tuple(p for r in results for p in (r.runs or (r,))),
                   unseen=first.unseen, catalog=first.catalog,
                   interpolated=first.interpolated)

    # -- per strategy -----------------------------------------------------------------
    def _recs(self, strategy: str) -> tuple:
        if strategy not in self.records:
            raise UnknownNameError("strategy", strategy, self.strategies)
        return self.records[strategy]

    def counts(self, strategy: str, subgoal: str | None = None) -> dict[str, int]:
        """Trials and results of a strategy (optionally of one subgoal).

        Returns
        -------
        dict
            ``{"trials", "success", "failure", "undecided"}``.
        """
        recs = [r for r in self._recs(strategy) if subgoal is None or r.subgoal == subgoal]
        out = {"trials": len(recs)}
        for res in RESULTS:
            out[res] = sum(r.result == res for r in recs)
        return out

    def successes_by_probe(self, strategy: str) -> int:
        """Successes where a probe had already left the object in pieces."""
        return sum(r.result == "success" and r.reason == BY_PROBE_REASON
                   for r in self._recs(strategy))

    def steps(self, strategy: str) -> list[dict[str, float]]:
        """Per step, the shares of trials gathering information / done best / done other.

        Returns
        -------
        list of dict, length max_steps
            ``{"info", "best", "other"}`` shares summing to 1 (see the class notes).
        """
        recs = self._recs(strategy)
        out = []
        for s in range(self.max_steps):
            tally = dict.fromkeys(STEP_KINDS, 0)
            for r in recs:
                # a trial that acted before step s keeps its task action's kind
                # (a planner that stopped without acting is still "info")
                kind = r.kinds[s] if s < len(r.kinds) else (r.kinds[-1] if r.acted else "info")
                tally[kind] += 1
            n = max(len(recs), 1)
            out.append({k: tally[k] / n for k in STEP_KINDS})
        return out

    def per_seed(self, strategy: str) -> dict[int, float]:
        """The strategy's success rate on each run seed."""
        return {r.seed: r.summary_rates(strategy)["success_rate"]
                for r in (self.runs or (self,))}

    def summary_rates(self, strategy: str) -> dict[str, float]:
        """``{"success_rate", "failure_rate", "undecided_rate"}`` of a strategy."""
        c = self.counts(strategy)
        n = max(c["trials"], 1)
        return {f"{res}_rate": c[res] / n for res in RESULTS}

    def per_category(self, strategy: str) -> dict[str, dict[str, int]]:
        """Trials and results of a strategy per true object category, in first-met order.

        Returns
        -------
        dict of str to dict
            ``{category: {"trials", "success", "failure", "undecided"}}``.
        """
        out: dict[str, dict[str, int]] = {}
        for r in self._recs(strategy):
            c = out.setdefault(r.category, {"trials": 0, **dict.fromkeys(RESULTS, 0)})
            c["trials"] += 1
            c[r.result] += 1
        return out

    def oracle_rates(self) -> dict | None:
        """The clairvoyant bounds on the run's objects, or None without an oracle.

        Returns
        -------
        dict or None
            ``{"trials", "any_action", "best_action", "any_action_rate",
            "best_action_rate"}``: trials where some task action of the subgoal succeeds
            on a fresh copy of the object, and where one of the true category's best ones
            does (a perfect perceiver acting at once).
        """
        if self.oracle is None:
            return None
        n = len(self.oracle)
        anyw = sum(bool(row["works"]) for row in self.oracle)
        best = sum(any(a in row["works"] for a in row["best"]) for row in self.oracle)
        return {"trials": n, "any_action": anyw, "best_action": best,
                "any_action_rate": anyw / n if n else 0.0,
                "best_action_rate": best / n if n else 0.0}

    def paired(self, by_task_action: bool = False) -> list[dict]:
        """Paired comparisons of every two strategies on the same trials.

        Common random numbers make the runs a paired design: trial ``i`` of a seed meets
        the same object and noise under every strategy. For each pair ``(a, b)`` (in the
        order of ``strategies``), ``a_only`` counts trials that succeed under ``a`` and not
        under ``b``, ``b_only`` the reverse; ``p_value`` is the exact McNemar test
        (:func:`mcnemar_p`) of success between them.

        Parameters
        ----------
        by_task_action : bool
            Count only successes the task action made (not those where a probe had left
            the object in pieces, :data:`BY_PROBE_REASON`).

        Returns
        -------
        list of dict
            ``{"a", "b", "a_only", "b_only", "p_value"}``.
        """
        def ok(r) -> bool:
            return r.result == "success" and not (by_task_action
                                                  and r.reason == BY_PROBE_REASON)

        out = []
        runs = self.runs or (self,)
        for i, a in enumerate(self.strategies):
            for b in self.strategies[i + 1:]:
                a_only = b_only = 0
                for run in runs:
                    ok_b = {r.index: ok(r) for r in run.records[b]}
                    for r in run.records[a]:
                        if r.index not in ok_b:
                            continue
                        sa, sb = ok(r), ok_b[r.index]
                        a_only += sa and not sb
                        b_only += sb and not sa
                out.append({"a": a, "b": b, "a_only": a_only, "b_only": b_only,
                            "p_value": mcnemar_p(a_only, b_only)})
        return out

    def summary(self, strategy: str) -> dict:
        """The JSON summary of one strategy (see :meth:`to_dict`)."""
        c = self.counts(strategy)
        n = c["trials"]
        ci = {res: list(wilson_interval(c[res], n)) for res in ("success", "failure")}
        recs = self._recs(strategy)
        return {
            "success_rate": c["success"] / n if n else 0.0,
            "failure_rate": c["failure"] / n if n else 0.0,
            "ci95": ci[self.headline],
            "ci95_of": f"{self.headline}_rate",
            "undecided_rate": c["undecided"] / n if n else 0.0,
            "successes": c["success"],
            "failures": c["failure"],
            "undecided": c["undecided"],
            "ci95_success": ci["success"],
            "ci95_failure": ci["failure"],
            "successes_by_probe": self.successes_by_probe(strategy),
            "best_rate": sum(r.acted and r.kinds[-1] == "best" for r in recs) / n if n else 0.0,
            "mean_steps": float(np.mean([len(r.actions) for r in recs])) if n else 0.0,
            "per_subgoal": {sg: self.counts(strategy, sg) for sg in self.subgoals},
            "steps": self.steps(strategy),
            "per_seed": {str(k): v for k, v in self.per_seed(strategy).items()},
            "per_category": self.per_category(strategy),
            **({} if (o := self.oracle_rates()) is None
               else {"regret": o["any_action_rate"] - c["success"] / max(n, 1)}),
        }

    def to_dict(self) -> dict:
        """The result as plain JSON-ready data.

        Returns
        -------
        dict
            ``{"task", "seed", "trials", "strategies": {name: {"success_rate",
            "failure_rate", "ci95": [lo, hi], "per_subgoal": {subgoal: {"trials", "success",
            "failure"}}, "steps": [{"info", "best", "other"}, ...]}}}``, plus
            ``"max_steps"``, ``"headline"``, ``"no_task_action"``, ``"rewards"`` and, per
            strategy, ``"ci95_of"`` (which rate ``ci95`` bounds: the task's headline,
            ``"success_rate"`` for salad, ``"failure_rate"`` for food), ``"ci95_success"``,
            ``"ci95_failure"``, ``"undecided_rate"``, the counts, ``"successes_by_probe"``
            (successes where a probe had already left the object in pieces), ``"best_rate"``
            (share of trials whose task action was a best one) and ``"mean_steps"``; per
            subgoal also
            ``"undecided"``. Rates are shares in [0, 1]; intervals are Wilson 95 %.

            For the benchmark protocol: ``"seeds"`` (the run seeds pooled; ``"trials"`` is
            their total), ``"unseen"`` (training categories held out), ``"paired"``
            (:meth:`paired`) and, when the run computed it, ``"oracle"``:
            ``{"any_action_rate", "best_action_rate"}`` (:meth:`oracle_rates`); per strategy
            ``"per_seed"`` (``{seed: success_rate}``), ``"per_category"``
            (:meth:`per_category`) and, with the oracle, ``"regret"`` (the oracle's
            ``any_action_rate`` minus the strategy's ``success_rate``).
            ``"paired_by_task_action"`` is :meth:`paired` counting only the successes
            the task action made.
        """
        out = {
            "task": self.task,
            "seed": self.seed,
            "seeds": list(self.seeds),
            "trials": self.trials,
            "max_steps": self.max_steps,
            "headline": self.headline,
            "no_task_action": self.no_task_action,
            "rewards": self.rewards,
            "unseen": list(self.unseen),
            "strategies": {s: self.summary(s) for s in self.strategies},
            "paired": self.paired(),
            "paired_by_task_action": self.paired(by_task_action=True),
        }
        o = self.oracle_rates()
        if o is not None:
            out["oracle"] = {k: o[k] for k in ("any_action_rate", "best_action_rate")}
        if self.catalog is not None:  # only a user catalog's run: earlier JSON unchanged
            out["catalog"] = self.catalog
            out["interpolated"] = list(self.interpolated)
        return out

    def __str__(self) -> str:
        lines = []
        undecided = ("a trial without a task action failed" if self.no_task_action == "failure"
                     else "a trial without a task action is undecided (neither)")
        seeds = (f"seed {self.seed}" if len(self.seeds) == 1
                 else f"seeds {_seed_text(self.seeds)}")
        held = f", held out: {', '.join(self.unseen)}" if self.unseen else ""
        lines.append(f"task {self.task!r}: {self.trials} trials per strategy, at most "
                     f"{self.max_steps} steps, {seeds}, reward table {self.rewards!r}{held}")
        lines.append(f"success = the task action reached the subgoal in the kitchen; {undecided}")
        if self.catalog is not None:
            lines.append(f"food catalog {self.catalog!r}" + (
                f"; no reward-table column for {', '.join(self.interpolated)}: its rewards "
                "are interpolated from the table's prototypes" if self.interpolated else ""))
        lines.append("")
        w = max(8, *(len(s) for s in self.strategies),
                *((len("oracle: best action"),) if self.oracle is not None else ()))
        hl = self.headline
        head = (f"{'strategy':<{w}}  {'success':>14}  {'failure':>14}  {'undecided':>14}  "
                f"95% CI of {hl} rate")
        lines.append(head)
        for s in self.strategies:
            c = self.counts(s)
            n = c["trials"]

            def cell(k, c=c, n=n):
                return f"{c[k]:>3}/{n:<3} {100 * c[k] / max(n, 1):5.1f}%"

            lo, hi = wilson_interval(c[hl], n)
            lines.append(f"{s:<{w}}  {cell('success')}  {cell('failure')}  "
                         f"{cell('undecided')}  [{100 * lo:.1f}, {100 * hi:.1f}] %")
        o = self.oracle_rates()
        if o is not None:
            n = o["trials"]
            for label, k in (("oracle: best action", "best_action"),
                             ("oracle: any action", "any_action")):
                lo, hi = wilson_interval(o[k], n)
                lines.append(f"{label:<{w}}  {o[k]:>3}/{n:<3} {100 * o[k] / max(n, 1):5.1f}%"
                             f"  (clairvoyant, on fresh copies of the same objects; success "
                             f"[{100 * lo:.1f}, {100 * hi:.1f}] %)")
            lines.append("regret (oracle's any-action rate minus success): " + ", ".join(
                f"{s} {100 * (o['any_action_rate'] - self.summary_rates(s)['success_rate']):.1f}"
                " points" for s in self.strategies))
        if len(self.seeds) > 1:
            lines.append("success per seed: " + "; ".join(
                f"{s} " + " ".join(f"{100 * v:.0f}" for v in self.per_seed(s).values())
                for s in self.strategies) + " %")
        pairs = self.paired()
        if pairs:
            lines.append("paired (same trials): " + "; ".join(
                f"{p['a']} vs {p['b']}: {p['a_only']} / {p['b_only']} succeed only under one, "
                f"McNemar p = {_p_text(p['p_value'])}" for p in pairs))
        made = {s: self.successes_by_probe(s) for s in self.strategies}
        if any(made.values()):
            lines.append("successes a probe made (the object was in pieces before the task "
                         "action): " + ", ".join(f"{s} {k}" for s, k in made.items()))
            if pairs:
                lines.append("paired, successes the task action made: " + "; ".join(
                    f"{p['a']} vs {p['b']}: {p['a_only']} / {p['b_only']}, p = "
                    f"{_p_text(p['p_value'])}" for p in self.paired(by_task_action=True)))
        lines.append("")
        lines.append("per subgoal: success / failure / trials (cf. the paper's Table III)")
        cols = [*self.subgoals, "all"]
        lines.append(f"{'strategy':<{w}}  " + "  ".join(f"{c:>11}" for c in cols))
        for s in self.strategies:
            cells = []
            for sg in cols:
                c = self.counts(s, None if sg == "all" else sg)
                cells.append(f"{c['success']}/{c['failure']}/{c['trials']}")
            lines.append(f"{s:<{w}}  " + "  ".join(f"{c:>11}" for c in cells))
        lines.append("")
        lines.append("per step: % of trials still gathering information / done with the best "
                     "task action / done with another (cf. Figs. 10, 11)")
        lines.append(f"{'strategy':<{w}}  " + "  ".join(
            f"{'step ' + str(k + 1):>11}" for k in range(self.max_steps)))
        for s in self.strategies:
            cells = [f"{100 * d['info']:.0f}/{100 * d['best']:.0f}/{100 * d['other']:.0f}"
                     for d in self.steps(s)]
            lines.append(f"{s:<{w}}  " + "  ".join(f"{c:>11}" for c in cells))
        return "\n".join(lines)


def _p_text(p: float) -> str:
    return f"{p:.2g}" if p < 0.01 else f"{p:.3f}"


def _seed_text(seeds) -> str:
    """``1-10`` for a run of consecutive seeds, else a comma list."""
    seeds = list(seeds)
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)
