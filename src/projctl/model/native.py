r"""The compiled evaluator: Pinocchio's C++ API behind a C interface that numba calls.

Profiling the numba path (docs/performance.md) showed the Python bindings as the floor:
each ``getFrameJacobian`` returns a fresh numpy array, and every call crosses the
interpreter. ``_native/evaluator.cpp`` makes the same Pinocchio calls as
:class:`projctl.model.evaluator.BindingsEvaluator` (computeAllTerms, updateFramePlacements,
LOCAL frame Jacobians and accelerations) and writes the results into preallocated
buffers; the compiled kernels of :mod:`projctl._kernels.evaluator` call it directly, so that a whole
control step or a whole RK4 period is one call from Python.

It is compiled on first use against the Pinocchio that is installed (its headers,
``libpinocchio_default`` and Boost.Serialization ship in the ``pin`` wheels), so the two
can never disagree on a version, and kept in a cache directory keyed by the source, the
Pinocchio version, the install prefix and the compiler (about 20 s, once per machine
and environment). The model travels as Pinocchio's own text serialization
(``Model.saveToString``), so any Pinocchio model works.

Environment:
    PROJCTL_NATIVE=0: never build or use it (the Python-bindings path is used instead,
        with the same results).
    PROJCTL_CACHE_DIR: where the library is kept (default ``$XDG_CACHE_HOME/projctl``,
        else ``~/.cache/projctl``).
    CXX: the C++ compiler (default ``c++``).
"""

from __future__ import annotations

import ctypes
import fcntl
import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import NativeError

SOURCE = Path(__file__).with_name("_native") / "evaluator.cpp"

# The compile definitions Pinocchio's CMake targets export (pinocchio-targets.cmake):
# its joint variant needs longer Boost.MPL lists, and with template instantiation the
# algorithms are taken from libpinocchio_default instead of being compiled again.
_DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "NDEBUG",
)

_ERR_LEN = 512


def enabled() -> bool:
    """False when the environment asks for the Python path (``PROJCTL_NATIVE=0``)."""
    return os.environ.get("PROJCTL_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")


def pinocchio_prefix() -> Path:
    """The install prefix of the imported Pinocchio (the directory holding include/pinocchio)."""
    here = Path(pin.__file__).resolve().parent
    for p in [here, *here.parents]:
        if (p / "include" / "pinocchio" / "multibody.hpp").is_file():
            return p
    raise NativeError(f"no Pinocchio headers (include/pinocchio) above {here}; install the 'pin' wheel "
                      "or set PROJCTL_NATIVE=0")


def _cache_dir() -> Path:
    if os.environ.get("PROJCTL_CACHE_DIR"):
        return Path(os.environ["PROJCTL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    path = Path(base) / "projctl"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:  # a read-only home: a private folder in the temporary directory
        path = Path(tempfile.gettempdir()) / f"projctl-{os.getuid()}"
    return path


def _compiler() -> str:
    cxx = os.environ.get("CXX", "c++")
    if shutil.which(cxx) is None:
        raise NativeError(f"no C++ compiler {cxx!r} on PATH; install one (g++) or set CXX, "
                          "or set PROJCTL_NATIVE=0")
    return cxx


def _command(cxx: str, prefix: Path, out: Path) -> list[str]:
    lib = prefix / "lib"
    return [cxx, "-O2", "-std=c++17", "-fPIC", "-shared", "-w",
            *[f"-D{d}" for d in _DEFINES],
            f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}",
            str(SOURCE), "-o", str(out),
            f"-L{lib}", "-lpinocchio_default", "-lboost_serialization", f"-Wl,-rpath,{lib}"]


def library_path() -> Path:
    """Where the library for this environment is (or will be) kept."""
    cxx = _compiler()
    prefix = pinocchio_prefix()
    version = subprocess.run([cxx, "--version"], check=False, capture_output=True, text=True).stdout.splitlines()[:1]
    key = hashlib.sha256("\n".join(
        [SOURCE.read_text(), pin.__version__, str(prefix), sys.version, *version,
         " ".join(_command(cxx, prefix, Path("out")))]).encode()).hexdigest()[:16]
    return _cache_dir() / f"projctl_evaluator_{key}.so"


def build(verbose: bool = False) -> Path:
    """Compile the evaluator if it is not in the cache yet; return its path.

    Raises:
        NativeError: no compiler, no Pinocchio headers, or the compilation failed.
    """
    path = library_path()
    if path.is_file():
        return path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NativeError(f"cannot create the cache directory {path.parent} ({exc}); set PROJCTL_CACHE_DIR") from exc
    # One compilation at a time per cache directory; the others wait and reuse it.
    with open(path.parent / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.is_file():
            return path
        if verbose:
            print(f"projctl: compiling the Pinocchio evaluator into {path} (once, about 20 s)", file=sys.stderr)
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            out = Path(tmp) / path.name
            proc = subprocess.run(_command(_compiler(), pinocchio_prefix(), out), check=False, capture_output=True,
                                  text=True)
            if proc.returncode != 0:
                raise NativeError("compiling the Pinocchio evaluator failed (set PROJCTL_NATIVE=0 to do "
                                  f"without it):\n{proc.stderr[-4000:]}")
            os.replace(out, path)
    return path


@functools.lru_cache(maxsize=1)
def functions() -> tuple[Any, Any, Any]:
    """(new, free, evaluate): the C functions of the loaded library (built if needed)."""
    lib = ctypes.CDLL(str(build()))
    new = lib.projctl_evaluator_new
    new.restype = ctypes.c_void_p
    new.argtypes = [ctypes.c_char_p, ctypes.c_int64, ctypes.POINTER(ctypes.c_int64), ctypes.c_int64,
                    ctypes.c_char_p, ctypes.c_int64]
    free = lib.projctl_evaluator_free
    free.restype = None
    free.argtypes = [ctypes.c_void_p]
    dbl = ctypes.POINTER(ctypes.c_double)
    evaluate = lib.projctl_evaluate
    evaluate.restype = ctypes.c_int64
    evaluate.argtypes = [ctypes.c_void_p, dbl, dbl, ctypes.c_int64, ctypes.c_int64, dbl, dbl, dbl, dbl, dbl, dbl]
    return new, free, evaluate


@functools.lru_cache(maxsize=1)
def available() -> bool:
    """Whether the evaluator can be used here (enabled, built and loaded); warns once if not."""
    if not enabled():
        return False
    try:
        functions()
    except (NativeError, OSError) as exc:
        warnings.warn(f"projctl: the compiled Pinocchio evaluator is unavailable, using the slower "
                      f"Python path ({exc})", RuntimeWarning, stacklevel=2)
        return False
    return True


class Evaluator:
    """A copy of a Pinocchio model, its Data and a list of frames, on the C++ side.

    The copy is taken when the evaluator is made: later changes to the Python model do
    not reach it (make a new Mechanism, as :meth:`Mechanism.perturbed` does).

    Attributes:
        handle: the C pointer to the model copy, passed to the compiled kernels.
        evaluate: the C function projctl_evaluate (see evaluator.cpp).
        address: its address, which the compiled kernels call.
    """

    def __init__(self, model: pin.Model, frames: list[int]) -> None:
        new, self._free, self.evaluate = functions()
        text = model.saveToString().encode()
        ids = np.ascontiguousarray(frames, dtype=np.int64)
        err = ctypes.create_string_buffer(_ERR_LEN)
        handle = new(text, len(text), ids.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), ids.size, err, _ERR_LEN)
        if not handle:
            raise NativeError(f"the evaluator could not load the model: {err.value.decode(errors='replace')}")
        self.handle: int = int(handle)
        self.address: int = ctypes.cast(self.evaluate, ctypes.c_void_p).value or 0
        self.frames = len(frames)

    def __del__(self) -> None:
        handle, self.handle = getattr(self, "handle", 0), 0
        if handle:
            self._free(handle)
