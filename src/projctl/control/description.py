r"""Controller descriptions for C++ control loops (``projctl export``).

A description is one text file holding everything the compiled core needs to run the same
tracking controller without Python: the Pinocchio model (its own text serialization), the
evaluation plan of the closures and the task, the law and its gains, the passive-joint
estimator, the drives (the encoder offsets the controller removes from its readings, the
motor friction it compensates), the allocation with its torque limits, weights, preload
pattern and internal preload, the near-singular torque cap, the contacts a legged robot
stands on (each one's closure rows, wrench map, friction pyramid, normal-force floor and
sole), and the desired motion. ``cpp/include/projctl/description.hpp`` states the format and
``projctl::load_description`` reads it; ``cpp/examples/track.cpp`` runs it in a loop.

Write one with ``projctl.simulation.storage.write_text_atomic(path, description_text(ctrl))``
(``projctl export`` does). A trajectory with a compiled form (``Sinusoid``, ``Constant``,
``MinimumJerk``, ``Waypoints``, ``SampledTrajectory``) travels as that form; any other (a
Python callable) as its samples on the control grid over ``duration`` [s] (the controller
holds the last sample afterwards). The law travels by name (version 4); the contacts since
version 5; the hub (a floating base's coordinates, the null space's route through them) since
version 6.
"""

from __future__ import annotations

import numpy as np

from .._kernels.layout import TARGET_PIECEWISE, TARGET_TABLE, table_target
from ..core.allocation import Preload
from ..errors import InputError
from .laws import TrackingController
from .trajectory import sample_on_grid

VERSION = 6


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _vector(name: str, v) -> str:
    v = np.ravel(np.asarray(v, dtype=float))
    return f"{name} {v.size} {_numbers(v)}".rstrip()


def _matrix(name: str, M) -> str:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.size == 0:
        return f"{name} {M.shape[0] if M.ndim == 2 else 0} {M.shape[1] if M.ndim == 2 else 0}"
    return f"{name} {M.shape[0]} {M.shape[1]} {_numbers(M)}"


def _contact_records(mech) -> list[str]:
    """``contacts K``, then per contact ``contact row size mu min_normal faces flat half_length
    half_width torsion weight <name's bytes> <name>`` and its ``wrench`` (6 x size): the
    compiled contact set the Python controller hands its core (projctl.model.legged)."""
    if not mech.contacts:
        return ["contacts 0"]
    from ..model.legged import contact_set

    lines = [f"contacts {len(mech.contacts)}"]
    for c in contact_set(mech).contacts:
        lines.append(f"contact {c.row} {c.size} {c.mu!r} {c.min_normal!r} {c.faces} {int(c.flat)} {c.half_length!r} "
                     f"{c.half_width!r} {c.torsion!r} {c.weight!r} {len(c.name.encode())} {c.name}")
        lines.append(_matrix("wrench", c.wrench))
    return lines


def description_text(controller: TrackingController, duration: float = 10.0) -> str:
    """The description of ``controller`` (see the module docstring).

    Raises:
        InputError: the controller's step is not the compiled one (the "assemble"
            estimator, a baseline form), or its preload is a schedule of patterns by time.
    """
    if not isinstance(controller, TrackingController):
        raise InputError(f"controller must be a TrackingController, got {type(controller).__name__}")
    fused = controller.compiled_step()
    if fused is None:
        raise InputError("this controller has no compiled step (the dynamic or integrating estimator and the "
                         "projected form are needed): it cannot run in C++")
    sched = controller.preload
    if sched is not None and not isinstance(sched, Preload):
        raise InputError("the C++ controller takes one preload pattern, and this controller has a schedule of "
                         "patterns by time: export one pattern (a Preload) or run the schedule from Python")
    if not duration > 0.0:
        raise InputError(f"duration must be positive [s], got {duration!r}")
    mech = controller.mechanism
    plan = mech.plan
    sizes = plan.sizes(controller.task)
    est = controller.estimator
    law = controller.law_params
    rate = controller.rate
    target = controller.compiled_target
    if target is None:
        steps = int(round(duration * rate)) + 1
        table = sample_on_grid(controller.trajectory, np.arange(steps) / rate, controller.k)
        target = table_target(table, 0.0, 1.0 / rate)
    alloc = controller._allocation_settings()
    ints, S, Rt, pt = plan.kernel
    lines = [f"projctl-description {VERSION}",
             "sizes " + " ".join(str(v) for v in sizes[:6]),
             f"task {sizes.task_start} {sizes.task_stop}",
             f"frames {len(plan.frame_ids)} " + " ".join(str(f) for f in plan.frame_ids),
             f"maps {plan.maps}"]
    for k in range(plan.maps):
        lines.append(" ".join(str(int(i)) for i in ints[k]) + " " + _numbers(S[k]) + " " + _numbers(Rt[k]) + " "
                     + _numbers(pt[k]))
    lines += [f"law {law.name} {float(law.damping)!r} {float(law.rtol)!r}", _matrix("Kp", law.Kp), _matrix("Kd", law.Kd),
              _vector("active", law.active), _vector("passive", law.passive), _vector("hub", law.hub),
              _matrix("Kw", est.params.Kw),
              f"estimator {int(est.params.dynamic)} {float(est.params.jump_threshold)!r} "
              f"{float(est.params.jump_time)!r} {float(est.max_gap)!r}",
              f"singular_margin {float(controller.singular_margin)!r}", f"rate {float(rate)!r}",
              _vector("home", mech.home),
              _vector("encoder_offset", mech.encoder_offset if mech.encoder_offset is not None else []),
              _vector("viscous", controller.friction.viscous if controller.friction is not None else []),
              _vector("coulomb", controller.friction.coulomb if controller.friction is not None else []),
              f"friction_velocity {float(controller.friction.velocity if controller.friction else 1e-2)!r}",
              f"allocation {alloc.method}", _vector("limit", alloc.limit), _vector("weights", alloc.weights),
              _vector("signs", alloc.signs), _vector("floor", alloc.floor), _vector("internal", alloc.internal),
              _vector("singular_cap", [] if controller.singular_torque_cap is None else controller.singular_torque_cap),
              *_contact_records(mech),
              f"target {target.kind} {float(target.t0)!r} {float(target.h)!r}",
              _vector("p0", target.p0), _vector("p1", target.p1), _vector("p2", target.p2), _vector("p3", target.p3),
              _matrix("table", target.table if target.kind in (TARGET_TABLE, TARGET_PIECEWISE) else np.zeros((0, 0)))]
    model = mech.model.saveToString()
    return "\n".join(lines) + f"\nmodel {len(model.encode())}\n" + model
