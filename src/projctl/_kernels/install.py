"""Where the compiled core is installed: its CMake config, for C++ programs that link it."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from ..errors import ProjctlError


def package_dir() -> Path:
    """The folder holding ``projctl._core``, ``lib/`` and ``include/`` of the installed package."""
    spec = importlib.util.find_spec("projctl._core")
    if spec is None or spec.origin is None:
        raise ProjctlError("the compiled core (projctl._core) is not installed: reinstall projctl with pip")
    return Path(spec.origin).parent


def cmake_dir() -> str:
    """The folder of projctl's CMake config, for ``find_package(projctl)`` in a C++ project
    (``-DCMAKE_PREFIX_PATH=$(projctl cmake-dir)``)."""
    return str(package_dir() / "lib" / "cmake" / "projctl")
