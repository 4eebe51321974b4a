"""Every exception projctl raises on purpose.

All derive from :class:`ProjctlError`, so ``except projctl.ProjctlError`` catches
them all. Input errors also derive from :class:`ValueError` so that generic code
that expects ``ValueError`` for bad arguments keeps working.
"""

from __future__ import annotations


class ProjctlError(Exception):
    """Base class of every error raised by projctl."""


class InputError(ProjctlError, ValueError):
    """An argument has the wrong shape, type or value.

    The message names the argument and says what to change.
    """


class ModelError(ProjctlError):
    """A mechanism description is inconsistent (unknown joint or frame, d <= 0, ...)."""


class AssemblyError(ProjctlError):
    """phi(q) = 0 could not be solved for the passive joints."""


class AssumptionError(ProjctlError):
    """Assumption 1 of the paper (A_p of full column rank) fails where it is needed."""


class SimulationError(ProjctlError):
    """A simulation produced a NaN or diverged; ``results`` holds the partial log."""

    def __init__(self, message: str, results: object | None = None) -> None:
        super().__init__(message)
        self.results = results


class IdentificationError(ProjctlError):
    """Calibration or identification cannot answer from these data (too few samples, an
    excitation too poor, parameters that cannot be identified); the message says which."""


class AssemblyModeWarning(UserWarning):
    """An assembly landed in another assembly mode than its guess's (the continuation crossed
    a singularity); the message names the leg blocks whose det A_p changed sign."""
