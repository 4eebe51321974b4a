"""Built-in mechanisms, by name: ``projctl.mechanisms.load("aghili-slider")``.

Each built-in has a ``Params`` dataclass with documented defaults and a consistent
home pose (phi(home) = 0).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from ..errors import InputError
from ..model.mechanism import Mechanism
from . import aghili_slider, biped, delta, delta_parallelogram, five_bar, four_rrr, stewart, three_leg
from .planar import Link, PlanarBuilder

BUILTINS: dict[str, tuple[Callable[..., Mechanism], str]] = {
    "aghili-slider": (aghili_slider.build, "the paper's four-link mechanism with a slider (n=3, d=2)"),
    "five-bar": (five_bar.build, "planar five-bar linkage (n=2, d=2)"),
    "three-leg": (three_leg.build, "three RR legs joined at one point, redundant (n=3, d=2)"),
    "four-rrr": (four_rrr.build, "planar 4RRR platform, redundant (n=4, d=3)"),
    "delta": (delta.build, "spatial Delta-type robot, universal elbows (n=3, d=3)"),
    "delta-parallelogram": (delta_parallelogram.build,
                            "Delta robot with ball-jointed parallelograms, idle spins locked (n=3, d=3)"),
    "stewart": (stewart.build, "6-UPS Gough-Stewart platform, universal and spherical joints (n=6, d=6)"),
    "biped": (biped.build, "planar biped on a floating pelvis, five-bar legs, flat feet on the ground (n=6, d=3)"),
}


def names() -> list[str]:
    """The names of the built-in mechanisms."""
    return list(BUILTINS)


def load(name: str, params=None) -> Mechanism:
    """Build the built-in mechanism ``name`` (see :func:`names`), with optional ``Params``
    (the ``Params`` dataclass of that built-in's module)."""
    if not isinstance(name, str) or name not in BUILTINS:
        raise InputError(f"unknown mechanism {name!r}; choose one of {names()}")
    build = BUILTINS[name][0]
    expected = sys.modules[build.__module__].Params
    if params is not None and not isinstance(params, expected):
        raise InputError(f"params of {name!r} must be a {expected.__module__}.Params or None, "
                         f"got {type(params).__name__}")
    return build(params)


__all__ = ["BUILTINS", "Link", "PlanarBuilder", "load", "names"]
