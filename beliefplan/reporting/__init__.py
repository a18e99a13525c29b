"""Reporting: what a run directory or a fitted latent model tells, as text, JSON and figures.

- :mod:`~beliefplan.reporting.report`: ``beliefplan report`` on a run directory (a trial's
  steps, beliefs and observations; figures; rendered frames).
- :mod:`~beliefplan.reporting.latent`: the latent perceivers' report (Table II rows,
  coverage after each probe, the filter's gain).
"""
