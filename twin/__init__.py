"""drill-twin: real-time streaming digital twin of a rotating drill string."""

from importlib.metadata import version

from twin.errors import TwinError

__all__ = ["TwinError"]
__version__ = version("drill-twin")
