"""Studies at scale: many closed-loop runs under drawn conditions, on Dask (``projctl study``).

:mod:`.spec` describes a study, :mod:`.trial` runs one trial, :mod:`.runner` runs them on a
Dask cluster, :mod:`.report` summarizes the table.
"""

from .runner import read_table, run_study
from .spec import PARAMETERS, StudySpec, load, parse

__all__ = ["PARAMETERS", "StudySpec", "load", "parse", "read_table", "run_study"]
