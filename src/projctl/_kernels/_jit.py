"""The one numba decorator of the kernels, and the direct call of a compiled kernel."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba as nb
import numpy as np

jit = nb.njit(cache=True, nogil=True)
"""Compiled on first call, cached on disk beside the sources."""


def entry_point(kernel: Any, *args: object) -> Callable[..., Any]:
    """The compiled entry of ``kernel`` for the types of ``args`` (compiled, or loaded from the
    cache, once).

    Calling it skips numba's per-call dispatch on the argument types, which costs about
    0.5 us for each named tuple of :mod:`.layout`, more than the kernel's own work on small
    mechanisms. The caller must pass arguments of exactly these types on every call
    (float64 C-contiguous arrays where the example had them): the hot-path objects that use
    it build their arguments themselves and check the user's readings first.
    """
    return kernel.compile(tuple(nb.typeof(a) for a in args))


def contiguous(x: np.ndarray) -> np.ndarray:
    """x as a C-contiguous float64 array (no copy when it is one): the type the compiled entries take."""
    return x if x.flags.c_contiguous and x.dtype == np.float64 else np.ascontiguousarray(x, dtype=np.float64)
