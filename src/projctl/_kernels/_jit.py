"""The one numba decorator of the kernels: compiled on first call, cached on disk beside the sources."""

from __future__ import annotations

import numba as nb

jit = nb.njit(cache=True, nogil=True)
