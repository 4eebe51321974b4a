"""The examples run."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))
MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"
# real_models.py reads the third-party models, like the other tests that need them.
NEEDS_MODELS = pytest.mark.skipif(not MODELS.is_dir(), reason="shared models folder absent")


@pytest.mark.parametrize("path", [pytest.param(p, marks=NEEDS_MODELS) if p.stem == "real_models" else p
                                  for p in EXAMPLES], ids=[p.stem for p in EXAMPLES])
def test_example_runs(path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", [str(path)])
    runpy.run_path(str(path), run_name="__main__")
    assert capsys.readouterr().out.strip()
