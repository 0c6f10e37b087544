"""walktraj: walking trajectories from smartphone sensors.

The package behind the reproducible companion to Li Yang's thesis *Walking trajectory analysis
using smartphone sensors* (University of Sydney, 2015). One module per stage:
:mod:`~walktraj.ingest` (reading logs), :mod:`~walktraj.datasets` (the walks of the book).
"""
from .ingest import LogFormatError, load
from .walk import Walk

__version__ = "0.1.0"
__all__ = ["load", "Walk", "LogFormatError", "__version__"]
