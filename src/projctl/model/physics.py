r"""A robot file checked as physics: the URDF's inertias, its mimic joints and its joint limits.

Pinocchio reads a URDF's numbers as they are: a negative mass or an inertia that no rigid
body has loads, and M(q) is then indefinite (a law computed with it pushes the wrong way).
These checks read the URDF's own elements, so each message names the link or joint as the
file does (Pinocchio merges the links welded by fixed joints):

* every link's mass m >= 0 [kg], finite;
* its rotational inertia about the centre of mass I (3 x 3, [kg m^2]) positive semi-definite,
  with principal moments I_1 <= I_2 <= I_3 that satisfy the triangle inequality
  I_1 + I_2 >= I_3 (every rigid body's do: I_1 + I_2 - I_3 = 2 int x_3^2 dm >= 0);
* a massless link has no rotational inertia (the intermediate bodies of multi-axis joints);
* a mimic joint (one joint's position a function of another's) is refused with its name:
  Pinocchio would read it as an independent joint, which it is not;
* the joint limits, where a joint declares both ``lower`` and ``upper`` (lower < upper), are
  returned for the home check (:func:`home_outside_limits`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ModelError

RELATIVE = 1e-9
"""The relative tolerance of the inertia checks: a violation smaller than this times the
largest principal moment is rounding in the file's decimals."""


@dataclass(frozen=True)
class UrdfFacts:
    """What the checks read: each joint's declared position limits (lower, upper) [rad or m]
    (only those that declare both, with lower < upper)."""

    limits: dict[str, tuple[float, float]] = field(default_factory=dict)


def _number(urdf: Path, what: str, text: str | None) -> float:
    try:
        value = float(text if text is not None else "nan")
    except ValueError:
        raise ModelError(f"{urdf}: {what} must be a number, got {text!r}") from None
    return value


def _check_inertial(urdf: Path, link: str, inertial: ET.Element) -> None:
    mass_el = inertial.find("mass")
    mass = _number(urdf, f"link {link!r}: mass", None if mass_el is None else mass_el.get("value"))
    if not np.isfinite(mass) or mass < 0.0:
        raise ModelError(f"{urdf}: link {link!r} has mass {mass:g} kg: a mass must be finite and >= 0")
    el = inertial.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = {k: _number(urdf, f"link {link!r}: inertia {k}", None if el is None else el.get(k, "0"))
              for k in keys}
    if not all(np.isfinite(v) for v in values.values()):
        raise ModelError(f"{urdf}: link {link!r} has a non-finite inertia {values} kg m^2")
    inertia = np.array([[values["ixx"], values["ixy"], values["ixz"]],
                        [values["ixy"], values["iyy"], values["iyz"]],
                        [values["ixz"], values["iyz"], values["izz"]]])
    moments = np.linalg.eigvalsh(inertia)
    tol = RELATIVE * max(float(np.abs(moments).max()), 1e-300)
    shown = np.array2string(moments, precision=4)
    if moments[0] < -tol:
        raise ModelError(f"{urdf}: link {link!r}: its inertia is not positive semi-definite (principal moments "
                         f"{shown} kg m^2): no rigid body has it; fix ixx ... izz")
    if moments[0] + moments[1] < moments[2] - tol:
        raise ModelError(f"{urdf}: link {link!r}: its principal moments {shown} kg m^2 break the triangle "
                         "inequality I1 + I2 >= I3 that every rigid body's satisfy; fix ixx ... izz")
    if mass == 0.0 and moments[2] > 0.0:
        raise ModelError(f"{urdf}: link {link!r} has no mass but a rotational inertia (principal moments {shown} "
                         "kg m^2); give it its mass")


def check_urdf(urdf: Path) -> UrdfFacts:
    """Check the URDF's links and joints as physics (the module's list); raise
    :class:`ModelError` naming the file, the link or joint, and the value."""
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ModelError(f"{urdf}: not a readable URDF ({type(exc).__name__}: {exc})") from exc
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is not None:
            _check_inertial(urdf, str(link.get("name")), inertial)
    mimic = [str(j.get("name")) for j in root.iter("joint") if j.find("mimic") is not None]
    if mimic:
        raise ModelError(f"{urdf}: mimic joints {mimic} are not supported (each would be read as an independent "
                         "joint); remove the mimic tag and model the coupling as a closure, or drive the joint as "
                         "a motor")
    limits: dict[str, tuple[float, float]] = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "prismatic") and limit is not None \
                and limit.get("lower") is not None and limit.get("upper") is not None:
            name = str(joint.get("name"))
            lo = _number(urdf, f"joint {name!r}: limit lower", limit.get("lower"))
            hi = _number(urdf, f"joint {name!r}: limit upper", limit.get("upper"))
            if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
                raise ModelError(f"{urdf}: joint {name!r} has the limits lower {lo:g} > upper {hi:g} (or not finite): "
                                 "give lower <= upper [rad or m]")
            if lo < hi:
                limits[name] = (lo, hi)
    return UrdfFacts(limits)


def home_outside_limits(facts: UrdfFacts, names: list[str], q: np.ndarray, slack: float = 1e-9) -> list[str]:
    """The joints of ``names`` (one per coordinate of q) whose home value lies outside the
    URDF's declared limits, each as "name = value outside [lower, upper]"."""
    out = []
    for name, value in zip(names, q):
        if name in facts.limits:
            lo, hi = facts.limits[name]
            if not lo - slack <= value <= hi + slack:
                out.append(f"{name} = {value:.4g} outside [{lo:.4g}, {hi:.4g}]")
    return out
