"""PyBullet, imported without its build-time banner on stderr.

The banner is printed by the C extension at import; the command line promises one clear
line on error, so the import runs with file descriptor 2 pointed at /dev/null.
"""

import os
import sys

try:
    _saved = os.dup(2)
except OSError:  # no usable stderr (embedded interpreters): import as is
    _saved = None
if _saved is not None:
    sys.stderr.flush()
    _null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(_null, 2)
try:
    import pybullet as p
    import pybullet_data
finally:
    if _saved is not None:
        os.dup2(_saved, 2)
        os.close(_saved)
        os.close(_null)

__all__ = ["p", "pybullet_data"]
