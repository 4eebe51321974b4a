"""The C++ unit tests (tests/cpp, CTest): the allocation against hand-derived closed forms,
the actuation's status order, cap and friction, each law of the registry against its closed
form, and the small kernels against Eigen's decompositions, built against the installed core
and run here, within the README's test command."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import projctl

SOURCE = Path(__file__).parent / "cpp"


def _tool(name: str) -> str | None:
    return shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))


def test_the_cpp_unit_tests_pass(tmp_path):
    cmake, ctest = _tool("cmake"), _tool("ctest")
    if cmake is None or ctest is None:
        pytest.skip("no cmake/ctest on this machine (pip install '.[test]' brings them)")
    generator = ["-G", "Ninja", f"-DCMAKE_MAKE_PROGRAM={_tool('ninja')}"] if _tool("ninja") else []
    build = tmp_path / "build"
    done = subprocess.run([cmake, "-S", str(SOURCE), "-B", str(build), *generator, "-DCMAKE_BUILD_TYPE=Release",
                           f"-DCMAKE_PREFIX_PATH={projctl.cmake_dir()}"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    done = subprocess.run([cmake, "--build", str(build)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    done = subprocess.run([ctest, "--test-dir", str(build), "--output-on-failure"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "100% tests passed, 0 tests failed out of 5" in done.stdout
