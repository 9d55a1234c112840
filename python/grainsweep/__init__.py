"""Python access to grainsweep: campaigns, results and fits as pandas DataFrames, from a
`grainsweep serve` (a URL) or a database file (through the grainsweep binary). See Client."""

from .client import Client
from .errors import GrainsweepError, UnknownColumn

__version__ = "0.1.0"
__all__ = ["Client", "GrainsweepError", "UnknownColumn", "__version__"]
