"""Reward tables: their file format, the built-in expert tables, interpolation, calibration.

The tables arrive with the planners; this package holds their data files.
"""
