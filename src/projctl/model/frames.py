r"""The maps a mechanism is described with: loop closures phi(q) = 0 and tasks x(q).

Both closures and frame tasks are :class:`FrameMap` s between a frame ``a`` and a frame
``b`` (or a fixed placement in the world):

* translation components: ``S_t R_ref^T (p_a - p_b)`` [m], with R_ref a fixed rotation of
  the reference axes in the world (identity: world axes);
* rotation components: ``S_r log3(R_b^T R_a)`` [rad], wrap-safe (a function of the
  rotation, in (-pi, pi]), components along the axes of frame b.

Their exact derivatives (A = dphi/dq everywhere, not only on the manifold, and the drift
Adot q_dot) use Pinocchio's frame Jacobians and accelerations and the derivatives of the
SO(3) logarithm; see ``docs/theory.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import ModelError


def _rotation(what: str, axes: object) -> np.ndarray:
    """A 3 x 3 rotation matrix, checked (ModelError names ``what``)."""
    out = np.asarray(axes, dtype=float)
    if out.shape != (3, 3) or not np.allclose(out.T @ out, np.eye(3), atol=1e-9):
        raise ModelError(f"{what} must be a 3 x 3 rotation matrix")
    return out


def _components(name: str, comps: Sequence[int]) -> tuple[int, ...]:
    try:
        out = tuple(int(c) for c in comps)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name} must be a sequence of axis indices among 0, 1, 2; got {comps!r}") from exc
    if any(c not in (0, 1, 2) for c in out) or len(set(out)) != len(out):
        raise ModelError(f"{name} must be distinct axis indices among 0, 1, 2 (x, y, z); got {comps!r}")
    return out


@dataclass(frozen=True)
class FrameMap:
    r"""Selected components of the relative pose of frame ``a`` with respect to ``b``.

    Args:
        frame_a: name of a frame of the model.
        frame_b: name of a frame of the model, or None for a fixed placement in the world.
        translation: components (0 = x, 1 = y, 2 = z) of R_ref^T (p_a - p_b) [m].
        rotation: components of log3(R_b^T R_a) [rad], along the axes of b.
        target: the world placement used as frame b when ``frame_b`` is None.
        axes: R_ref, the 3 x 3 rotation whose columns are the reference axes (in world)
            of the translation components; identity by default.
        name: a label for tables and errors.
    """

    frame_a: str
    frame_b: str | None = None
    translation: tuple[int, ...] = (0, 1, 2)
    rotation: tuple[int, ...] = ()
    target: pin.SE3 = field(default_factory=pin.SE3.Identity)
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "translation", _components("translation", self.translation))
        object.__setattr__(self, "rotation", _components("rotation", self.rotation))
        object.__setattr__(self, "axes", _rotation(f"axes of {self.label}", self.axes))
        if not isinstance(self.target, pin.SE3):
            raise ModelError(f"target of {self.label} must be a pinocchio.SE3")
        if self.size == 0:
            raise ModelError(f"{self.label} selects no component; give translation and/or rotation")

    @property
    def label(self) -> str:
        return self.name or f"{self.frame_a}-{self.frame_b or 'world'}"

    @property
    def size(self) -> int:
        return len(self.translation) + len(self.rotation)


class Closure(FrameMap):
    """A loop-closure constraint phi(q) = 0 between two frames (or a frame and the world).

    Typical cases: the paper's slider (``translation=(1,), rotation=(2,)`` against a
    world target), a planar point coincidence (``translation=(0, 1)``), a spherical
    joint (``translation=(0, 1, 2)``) and a weld (all six components).
    """


class FrameTask(FrameMap):
    """A task x(q): position components of a frame point and, optionally, orientation components.

    With ``frame_b`` None and the identity target, x is the world position of frame
    ``a`` (and the rotation vector log3 of its orientation).
    """


@dataclass(frozen=True)
class JointTask:
    """The task x = q[coordinates], e.g. the motor coordinates of a fully actuated mechanism."""

    coordinates: tuple[int, ...]
    name: str = "joints"

    @property
    def size(self) -> int:
        return len(self.coordinates)

    @property
    def label(self) -> str:
        return self.name


@dataclass(frozen=True)
class ComTask:
    """The task x = S R_ref^T (c - p): components of the mechanism's centre of mass c [m]
    (Pinocchio's, of every body), in world axes by default, from the point ``origin``.

    Args:
        translation: the components (0 = x, 1 = y, 2 = z) of R_ref^T (c - origin).
        axes: R_ref, the reference axes in world (identity by default).
        origin: the point p [m] the centre of mass is taken from (the world's origin).
        name: a label.
    """

    translation: tuple[int, ...] = (0, 1, 2)
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "com"

    def __post_init__(self) -> None:
        comps = _components("translation", self.translation)
        if not comps:
            raise ModelError(f"task {self.name!r}: a centre-of-mass task needs at least one translation component")
        object.__setattr__(self, "translation", comps)
        object.__setattr__(self, "axes", _rotation(f"axes of task {self.name!r}", self.axes))
        origin = tuple(float(x) for x in np.ravel(self.origin))
        if len(origin) != 3 or not all(np.isfinite(origin)):
            raise ModelError(f"origin of task {self.name!r} must be a point [x, y, z] [m]")
        object.__setattr__(self, "origin", origin)

    @property
    def size(self) -> int:
        return len(self.translation)

    @property
    def label(self) -> str:
        return self.name


@dataclass(frozen=True)
class StackedTask:
    """Several frame tasks tracked as one: their rows stacked in order (the pelvis pose and a
    swing foot's, say). The law tracks every row together, exactly where the degrees of
    freedom allow; the gains, one per row, weigh them."""

    parts: tuple[FrameTask | ComTask, ...]
    name: str = "stacked"

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        if not parts or not all(isinstance(p, (FrameMap, ComTask)) for p in parts):
            raise ModelError(f"task {self.name!r}: parts must be one or more frame or centre-of-mass tasks")
        object.__setattr__(self, "parts", parts)

    @property
    def size(self) -> int:
        return sum(p.size for p in self.parts)

    @property
    def label(self) -> str:
        return self.name


Task = FrameTask | JointTask | ComTask | StackedTask
