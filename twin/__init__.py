"""drill-twin: real-time streaming digital twin of a rotating drill string."""

from twin.errors import TwinError

__all__ = ["TwinError"]
__version__ = "0.1.0"
