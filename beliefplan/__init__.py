"""beliefplan: belief-space manipulation planning with haptic perception of deformable food."""

from importlib.metadata import PackageNotFoundError, version

from beliefplan.properties import PROPERTIES
from beliefplan.recording import HapticRecording

try:
    __version__ = version("beliefplan")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0+unknown"

__all__ = ["PROPERTIES", "HapticRecording", "__version__"]
