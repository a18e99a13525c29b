"""Experiments: fitted models, tasks run trial by trial, their records and results.

- :mod:`~beliefplan.experiment.models`: the perceiver and haptic categories fitted on the
  data set (cached); the unseen categories held out of them.
- :mod:`~beliefplan.experiment.config`: a run's settings, checked once (:class:`RunConfig`),
  the evaluation seeds; :mod:`~beliefplan.experiment.runner`: :func:`run_task` (a thin
  wrapper over :func:`run_config`) and :func:`resume_run`.
- :mod:`~beliefplan.experiment.trials`: one trial (object, random streams, decision loop);
  :mod:`~beliefplan.experiment.execution`: local worker processes or Ray actors.
- :mod:`~beliefplan.experiment.results`: trial records and the paper-like
  :class:`TaskResult`; :mod:`~beliefplan.experiment.rundir`: run directories and resume.
- :mod:`~beliefplan.experiment.ceiling`: the clairvoyant oracle;
  :mod:`~beliefplan.experiment.outcomes`: every task action on training instances (the
  outcome matrix, learned reward tables); :mod:`~beliefplan.experiment.calibration`: the
  calibrated reward table.
"""
