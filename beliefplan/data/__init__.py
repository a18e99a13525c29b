"""Data: the haptic data set, probed in the simulated kitchen and cached on disk.

:mod:`beliefplan.data.dataset` lays out the probes (instances per category, actions per
instance), runs them in parallel and caches the recordings under a key of everything that
shapes them. The recording type itself, :class:`beliefplan.recording.HapticRecording`, is
shared by every layer (the simulator makes them) and lives at the package's top.
"""
