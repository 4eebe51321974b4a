"""Argument checks shared by the package: each raises :class:`InputError` naming the argument."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from ..errors import InputError


def _float_array(name: str, value: object, what: str) -> np.ndarray:
    """``value`` as a float array; InputError for text, ragged or complex input."""
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name} must be a numeric {what}, got the text {value!r}")
    try:
        if np.iscomplexobj(value):  # type: ignore[arg-type]
            raise InputError(f"{name} must be real, got a complex {what}")
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{name} must be a numeric {what}, got {type(value).__name__} ({exc})") from exc


def as_number(name: str, value: object, *, positive: bool = False, nonnegative: bool = False,
              finite: bool = True) -> float:
    """``value`` as a float: a real number (not a bool or text), finite unless ``finite`` is False,
    and > 0 or >= 0 when asked."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    x = float(value)
    if math.isnan(x) or (finite and math.isinf(x)):
        raise InputError(f"{name} must be a finite number, got {x}")
    if positive and not x > 0.0:
        raise InputError(f"{name} must be positive, got {x}")
    if nonnegative and not x >= 0.0:
        raise InputError(f"{name} must be non-negative, got {x}")
    return x


def as_vector(name: str, value: object, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, of length ``size`` when given."""
    arr = _float_array(name, value, "vector")
    if arr.ndim == 0 and size == 1:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise InputError(f"{name} must be a 1-D vector, got an array of shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise InputError(f"{name} must have length {size}, got length {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or inf: {arr}")
    return arr


def choice(name: str, value: object, options: Sequence[str]) -> str:
    """``value`` when it is one of the ``options`` (strings), else InputError listing them."""
    if not isinstance(value, str) or value not in options:
        raise InputError(f"{name} must be one of {list(options)}, got {value!r}")
    return value


def as_1d(name: str, value: object, size: int | None = None) -> np.ndarray:
    """:func:`as_vector` that also takes a scalar as a vector of one."""
    arr = _float_array(name, value, "vector or number")
    return as_vector(name, arr.reshape(1) if arr.ndim == 0 else arr, size)


def fast_vector(name: str, value: object, size: int) -> np.ndarray:
    """:func:`as_vector` with a fast path for the common case (a finite float64 array of the size),
    for the control loop."""
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,)
            and math.isfinite(value.dot(value))):
        return value
    return as_vector(name, value, size)


def as_matrix(name: str, value: object, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array with the given shape."""
    arr = _float_array(name, value, "matrix")
    if arr.ndim != 2:
        raise InputError(f"{name} must be a 2-D matrix, got an array of shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows:
        raise InputError(f"{name} must have {rows} rows, got shape {arr.shape}")
    if cols is not None and arr.shape[1] != cols:
        raise InputError(f"{name} must have {cols} columns, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or inf")
    return arr


def gain_matrix(name: str, value: object, size: int) -> np.ndarray:
    """A symmetric positive-definite ``size x size`` gain from a scalar, a vector (diagonal) or a matrix."""
    arr = _float_array(name, value, "gain (a positive number, a vector or a matrix)")
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1:
        arr = np.diag(as_vector(name, arr, size))
    else:
        arr = as_matrix(name, arr, size, size)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or inf")
    if not np.allclose(arr, arr.T, rtol=1e-10, atol=1e-12):
        raise InputError(f"{name} must be symmetric")
    eig = np.linalg.eigvalsh(arr)
    if eig.min() <= 0.0:
        raise InputError(
            f"{name} must be positive definite (smallest eigenvalue {eig.min():.3g}); use positive gains"
        )
    return arr


def index_set(name: str, value: int | Sequence[int] | np.ndarray, size: int) -> np.ndarray:
    """Indices into ``range(size)``: an int n means the leading n coordinates."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        if not 0 < int(value) <= size:
            raise InputError(f"{name}: the count of active coordinates must be in 1..{size}, got {value}")
        return np.arange(int(value))
    try:
        idx = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a count or a sequence of indices") from exc
    if idx.ndim != 1 or idx.size == 0:
        raise InputError(f"{name} must be a non-empty sequence of coordinate indices, got {value!r}")
    if not np.issubdtype(idx.dtype, np.integer):
        raise InputError(f"{name} must hold integer indices, got dtype {idx.dtype}")
    if idx.min() < 0 or idx.max() >= size:
        raise InputError(f"{name}: indices must lie in 0..{size - 1}, got {idx.tolist()}")
    if np.unique(idx).size != idx.size:
        raise InputError(f"{name} has repeated indices: {idx.tolist()}")
    return idx.astype(int)


def positive_limits(name: str, value: object, size: int) -> np.ndarray:
    """Torque limits [N m]: a positive scalar (same for all) or a positive vector of length ``size``."""
    arr = _float_array(name, value, "limit (a positive number or one per motor)")
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    arr = as_vector(name, arr, size)
    if np.any(arr <= 0.0):
        raise InputError(f"{name} must be strictly positive, got {arr.tolist()}")
    return arr
