"""One controller, one call: ``update`` and ``torque`` are one call each into the compiled
controller, whose result holds views on the controller's own buffers; the estimator's state
lives in the compiled controller and is handed over between controllers; a Python
trajectory's values travel with the step and are checked in C++."""

from __future__ import annotations

import math

import numpy as np
import pytest

import projctl
from projctl import InputError, _core
from projctl.core.status import STATUSES


def _controller(paper_setup, **kw):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, **kw)
    ctrl.reset(q0[mech.active], q0[mech.passive])
    return mech, ctrl, q0, qd0


def test_the_result_is_a_read_only_view_overwritten_by_the_next_call(paper_setup):
    mech, ctrl, q0, qd0 = _controller(paper_setup)
    qa, va = q0[mech.active], qd0[mech.active]
    first = ctrl.update(0.0, qa, va)
    kept, tau = first.copy(), first.tau_a
    assert not tau.flags.writeable
    with pytest.raises(ValueError):
        tau[0] = 1.0
    second = ctrl.update(0.001, qa + 0.01, va)
    assert second is first  # the controller's own result object
    assert np.array_equal(tau, second.tau_a)  # the view sees the new step
    assert not np.array_equal(kept.tau_a, second.tau_a)  # the copy keeps the first
    # The copy is a step of its own: the same numbers as a fresh controller's first step.
    _, fresh, _, _ = _controller(paper_setup)
    np.testing.assert_array_equal(kept.tau_a, fresh.update(0.0, qa, va).tau_a)
    # torque has buffers of its own: it does not overwrite update's result.
    before = second.tau_a.copy()
    ctrl.torque(0.0, q0, qd0)
    np.testing.assert_array_equal(second.tau_a, before)


def test_the_status_vocabulary_is_declared_once():
    """The names the compiled core reports are Python's STATUSES, in order."""
    out = _core.ControlOutput(*([np.zeros(1)] * 9), 1.0, 1.0, 1.0)
    assert out.status == "baseline" and out.allocation is None
    for code, name in enumerate(STATUSES):
        assert _core.testing.status_name(code) == name


def test_a_python_trajectory_is_called_once_a_step_and_checked_in_cpp(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    calls = []

    def traj(t):
        calls.append(t)
        return path(t)

    ctrl = projctl.TrackingController(mech, traj)
    assert ctrl.compiled_target is None
    ctrl.reset(q0[mech.active], q0[mech.passive])
    calls.clear()
    reference = projctl.TrackingController(mech, path)  # the same motion, compiled
    reference.reset(q0[mech.active], q0[mech.passive])
    for i in range(5):
        t = i * 1e-3
        a = ctrl.update(t, q0[mech.active], qd0[mech.active])
        b = reference.update(t, q0[mech.active], qd0[mech.active])
        np.testing.assert_allclose(a.tau_a, b.tau_a, rtol=1e-12, atol=1e-12)
    assert calls == [i * 1e-3 for i in range(5)]

    def bad(kind):
        def f(t):
            x, v, a = path(t)
            return {"size": (x[:1], v, a), "nan": (x * math.nan, v, a), "list": (list(x), v, a)}[kind]
        return f

    for kind, match in (("size", "task's size 2"), ("nan", "not finite")):
        ctrl._trajectory = bad(kind)  # (past the setter's own check)
        with pytest.raises(InputError, match=match):
            ctrl.update(1.0, q0[mech.active], qd0[mech.active])
    ctrl._trajectory = bad("list")  # another type: converted, same numbers
    got = ctrl.update(1.0, q0[mech.active], qd0[mech.active]).tau_a.copy()
    ctrl._trajectory = path
    ctrl.reset(q0[mech.active], q0[mech.passive])
    reference.reset(q0[mech.active], q0[mech.passive])
    np.testing.assert_allclose(got, reference.update(1.0, q0[mech.active], qd0[mech.active]).tau_a, rtol=1e-12)


def test_an_estimator_shared_by_two_controllers_is_handed_over(paper_setup):
    """Two controllers taking turns with one estimator give the steps of one controller."""
    mech, path, q0, qd0 = paper_setup()
    est = projctl.PassiveJointEstimator(mech)
    a = projctl.TrackingController(mech, path, estimator=est)
    b = projctl.TrackingController(mech, path, estimator=est)
    alone = projctl.TrackingController(mech, path)
    for c in (a, alone):
        c.reset(q0[mech.active], q0[mech.passive])
    res = projctl.simulate(mech, projctl.TrackingController(mech, path), 0.02, 1000.0, q0, qd0)
    for i, (t, q, qd) in enumerate(zip(res.t, res.q, res.qdot)):
        turn = a if i % 2 == 0 else b
        got = turn.update(t, q[mech.active], qd[mech.active])
        ref = alone.update(t, q[mech.active], qd[mech.active])
        np.testing.assert_allclose(got.tau_a, ref.tau_a, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(est.qhat, alone.estimator.qhat, rtol=0, atol=1e-15)
        assert est.t == alone.estimator.t == pytest.approx(t)


def test_torque_is_refused_off_the_manifold_and_for_bad_states(paper_setup):
    mech, ctrl, q0, qd0 = _controller(paper_setup)
    far = q0.copy()
    far[mech.passive] += 0.1
    with pytest.raises(InputError, match="off the constraint manifold"):
        ctrl.torque(0.0, far, qd0)
    with pytest.raises(InputError, match="qdot"):
        ctrl.torque(0.0, q0, qd0[:2])
    with pytest.raises(InputError, match="q"):
        ctrl.torque(0.0, [math.nan] * mech.N, qd0)
    out = ctrl.torque(0.0, list(q0), qd0)  # a list is converted
    assert np.all(np.isfinite(out.tau_a)) and out.status == "ok"


def test_the_laws_are_chosen_by_name_in_the_core(paper_setup):
    """One registry of law names, the core's: a controller hands its law over by name, and
    a name the core does not know is refused naming the choices."""
    mech, ctrl, _, _ = _controller(paper_setup)
    assert ctrl.law_params.name == "consistent"
    with pytest.raises(ValueError, match="law must be one of 'paper', 'consistent', 'setpoint', got 'nope'"):
        projctl.control.laws.LawParams("nope", np.eye(2), np.eye(2), 0.0, 1e-9, mech.active.tolist(),
                                       mech.passive.tolist())
    setpoint = projctl.SetpointController(mech, mech.task_value(mech.home))
    assert setpoint.law_params.name == "setpoint"
