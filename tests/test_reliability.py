"""The reliability contract (docs/reliability.md): bad input is refused with the package's own
exception naming the argument, the controller's clock is checked, a rejected sample leaves the
controller usable, near-singular steps say so."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

import projctl
from projctl import InputError, Projection
from projctl.core.validation import as_number


# ------------------------------------------------------------------ type mistakes
@pytest.mark.parametrize("A", ["abc", [[1.0, 2.0], [3.0]], np.array([[1 + 1j, 0.0]]), [[np.nan, 1.0]]])
def test_projection_refuses_a_bad_jacobian(A):
    with pytest.raises(InputError, match="A"):
        Projection(A, 1)


def test_bounded_allocation_without_a_limit_is_refused():
    p = Projection(np.array([[1.0, 1.0, 1.0]]), 2)
    with pytest.raises(InputError, match="tau_max"):
        p.actuator_torque(np.zeros(3), method="bounded")


@pytest.mark.parametrize("kwargs, match", [({"Kp": "abc"}, "Kp"), ({"Kd": [1.0, 2.0, 3.0]}, "Kd"),
                                           ({"Kp": -1.0}, "Kp"), ({"rate": "1000"}, "rate"),
                                           ({"rate": math.inf}, "rate"), ({"damping": math.nan}, "damping"),
                                           ({"torque_limit": -1.0}, "torque_limit")])
def test_controller_refuses_bad_settings(paper_setup, kwargs, match):
    mech, path, _, _ = paper_setup()
    with pytest.raises(InputError, match=match):
        projctl.TrackingController(mech, path, **kwargs)


def test_settings_changed_between_steps_are_validated(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, allocation="bounded", torque_limit=3.2)
    ctrl.torque_limit = 2.0  # a scalar is one limit for every motor
    np.testing.assert_array_equal(ctrl.torque_limit, [2.0, 2.0, 2.0])
    for bad in (-1.0, [1.0, -1.0, 1.0], [1.0, 2.0], "x", math.nan):
        with pytest.raises(InputError, match="torque_limit"):
            ctrl.torque_limit = bad
    with pytest.raises(InputError, match="Kp"):
        ctrl.Kp = np.diag([1.0, -1.0])
    with pytest.raises(InputError, match="allocation"):
        ctrl.allocation = "fastest"
    out = ctrl.torque(0.0, q0, qd0)  # still usable, with the limit set above
    assert np.all(np.abs(out.tau_a) <= 2.0)


@pytest.mark.parametrize("name, params", [(["x"], None), ("five-bar", "y"), (3, None)])
def test_mechanisms_load_refuses_bad_arguments(name, params):
    with pytest.raises(InputError):
        projctl.mechanisms.load(name, params)


def test_as_number():
    assert as_number("x", np.float32(2.5)) == 2.5
    for bad in ("3", True, None, [1.0], math.nan, math.inf, 1 + 0j):
        with pytest.raises(InputError, match="x"):
            as_number("x", bad)
    with pytest.raises(InputError, match="positive"):
        as_number("x", 0.0, positive=True)


# ------------------------------------------------------------------ the loop's arguments
@pytest.mark.parametrize("kwargs, match", [({"duration": "3"}, "duration"), ({"duration": math.inf}, "duration"),
                                           ({"rate": math.inf}, "rate"), ({"divergence": math.nan}, "divergence"),
                                           ({"duration": 1e-4}, "control period"),
                                           ({"encoder": "exact"}, "encoder")])
def test_simulate_refuses_bad_arguments(paper_setup, kwargs, match):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    args = {"duration": 0.01, **kwargs}
    with pytest.raises(InputError, match=match):
        projctl.simulate(mech, ctrl, q0=q0, qdot0=qd0, **args)


def test_simulate_refuses_a_controller_of_another_mechanism(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    other = projctl.mechanisms.load("five-bar")
    ctrl = projctl.TrackingController(other, projctl.Constant(other.task_value(other.home)))
    with pytest.raises(InputError, match="built for 'five-bar'"):
        projctl.simulate(mech, ctrl, 0.01, q0=q0, qdot0=qd0)
    with pytest.raises(InputError, match="controller"):
        projctl.simulate(mech, "ctrl", 0.01)
    with pytest.raises(InputError, match="mechanism"):
        projctl.simulate("aghili-slider", ctrl, 0.01)


@pytest.mark.parametrize("field, value", [("noise", -1.0), ("resolution", math.nan), ("seed", 1.5)])
def test_encoder_refuses_bad_values(field, value):
    with pytest.raises(InputError, match=field):
        projctl.Encoder(**{field: value})


@pytest.mark.parametrize("field, value", [("alpha", math.nan), ("beta", -1.0), ("substeps", 0), ("rtol", "x")])
def test_plant_settings_refuse_bad_values(field, value):
    with pytest.raises(InputError, match=field):
        projctl.PlantSettings(**{field: value})


# ------------------------------------------------------------------ the clock
def test_a_bad_clock_sample_is_refused_and_the_next_good_one_works(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    ctrl.reset(q0[mech.active], q0[mech.passive])
    qa, va = q0[mech.active], qd0[mech.active]
    first = ctrl.update(0.0, qa, va).copy()
    state, clock = ctrl.estimator.state, ctrl.estimator.t
    for bad in (math.nan, math.inf, -math.inf, "0.001", None, -1.0):
        with pytest.raises(InputError, match="t "):
            ctrl.update(bad, qa, va)
        now = ctrl.estimator.state  # untouched
        np.testing.assert_array_equal(now.qhat, state.qhat)
        np.testing.assert_array_equal(now.feedforward, state.feedforward)
        assert (now.monitor, now.jumped, ctrl.estimator.t) == (state.monitor, state.jumped, clock)
    out = ctrl.update(0.001, qa, va)
    assert np.all(np.isfinite(out.tau_a)) and out.status == "ok"
    np.testing.assert_allclose(out.q, first.q, atol=1e-2)


def test_a_long_gap_restarts_the_estimator_instead_of_integrating(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    ctrl.reset(q0[mech.active], q0[mech.passive])
    qa, va = q0[mech.active], qd0[mech.active]
    ctrl.update(0.0, qa, va)
    ctrl.update(0.001, qa, va)
    before = ctrl.estimator.qhat_p
    out = ctrl.update(1e6, qa, va)  # a clock jump of 1e6 s
    assert ctrl.estimator.restarts == 1
    # Not integrated over the gap: the estimate stays where the readings put it.
    assert np.abs(ctrl.estimator.qhat_p - before).max() < 1e-2
    assert np.all(np.isfinite(out.tau_a))


# ------------------------------------------------------------------ near singularities, off the manifold
def test_near_singular_steps_say_so_once_and_can_be_capped(paper_setup, caplog):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    ctrl.singular_margin = 10.0  # every margin is below it: every step is near-singular
    ctrl.reset(q0[mech.active], q0[mech.passive])
    with caplog.at_level(logging.WARNING, logger="projctl"):
        outs = [ctrl.update(i * 1e-3, q0[mech.active], qd0[mech.active]) for i in range(5)]
    assert [o.status for o in outs] == ["near-singular"] * 5
    assert outs[0].allocation.status == "ok"  # the allocation's own status is kept
    assert sum("near a singularity" in r.message for r in caplog.records) == 1  # once per episode
    ctrl.singular_torque_cap = 0.5
    capped = ctrl.torque(0.0, q0, qd0)
    assert np.all(np.abs(capped.tau_a) <= 0.5) and np.abs(outs[0].tau_a).max() > 0.5


def test_compiled_and_python_loops_agree_on_near_singular_steps(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    runs = []
    for progress in (False, True):
        ctrl = projctl.TrackingController(mech, path)
        # the margin the motors see, sigma_act sigma_task (0.024-0.041 here), dips below it on
        # part of the path; each margin alone stays above (task 0.041, actuation 0.50)
        ctrl.singular_margin = 0.03
        runs.append(projctl.simulate(mech, ctrl, 1.0, q0=q0, qdot0=qd0, progress=progress))
    assert [r.meta["loop"] for r in runs] == ["compiled", "python"]
    assert list(runs[0].status) == list(runs[1].status)
    assert 0 < np.count_nonzero(runs[0].status == "near-singular") < len(runs[0])


def test_torque_refuses_a_state_off_the_manifold(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    with pytest.raises(InputError, match="off the constraint manifold"):
        ctrl.torque(0.0, q0 + 0.3, qd0)
    q, qdot = mech.project(q0 + 0.3, qd0)
    assert np.all(np.isfinite(ctrl.torque(0.0, q, qdot).tau_a))


def test_an_estimator_jump_is_reported_by_both_loops_and_cleared_by_reset():
    from projctl.apps.motions import default_motion

    mech = projctl.mechanisms.load("five-bar")
    traj, _, q0, qd0 = default_motion(mech)
    runs = {}
    for offset_deg in (5.0, 150.0):
        for progress in (False, True):
            ctrl = projctl.TrackingController(mech, traj)
            runs[offset_deg, progress] = projctl.simulate(
                mech, ctrl, 0.2, q0=q0, qdot0=qd0, qhat_p0=q0[mech.passive] + np.deg2rad(offset_deg),
                progress=progress)
            assert ctrl.estimator.jumped == (offset_deg > 100)
            ctrl.reset(q0[mech.active], q0[mech.passive])
            assert not ctrl.estimator.jumped
        assert list(runs[offset_deg, False].status) == list(runs[offset_deg, True].status)
    assert set(runs[5.0, False].status) == {"ok"}  # a small initial error converges: no jump
    jumped = runs[150.0, False].status
    # from the first correction on, while the estimate has not converged (it stalls here with
    # ||phi(q_hat)|| ~ 4e-4: the flag stays up)
    assert jumped[0] == "ok" and set(jumped[1:]) == {"estimator-jump"}


def test_the_jump_flag_clears_once_the_estimate_has_converged():
    from projctl.apps.motions import default_motion

    mech = projctl.mechanisms.load("five-bar")
    traj, _, q0, qd0 = default_motion(mech)
    for progress in (False, True):  # the compiled loop and the Python one
        ctrl = projctl.TrackingController(mech, traj)
        run = projctl.simulate(mech, ctrl, 0.5, q0=q0, qdot0=qd0, qhat_p0=q0[mech.passive] + np.deg2rad(120.0),
                               progress=progress)
        status = list(run.status)
        first = status.index("estimator-jump")
        last = len(status) - 1 - status[::-1].index("estimator-jump")
        assert set(status[first:last + 1]) == {"estimator-jump"} and set(status[last + 1:]) == {"ok"}
        assert last < 300 and not ctrl.estimator.jumped
        # cleared because it converged: from there on the estimate is the plant's passive angles
        error = run.qhat_p[last + 1:] - run.q[last + 1:, mech.passive]
        assert np.abs((error + np.pi) % (2 * np.pi) - np.pi).max() < 1e-3


def test_the_target_changed_between_steps_is_validated(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    with pytest.raises(InputError, match="trajectory"):
        ctrl.trajectory = "the path"
    with pytest.raises(InputError, match="x_d"):
        ctrl.trajectory = lambda t: (np.zeros(3), np.zeros(2), np.zeros(2))  # the task has 2 components
    assert ctrl.trajectory is path  # a refused target leaves the previous one
    ctrl.trajectory = projctl.Constant([0.0, 0.12])
    assert ctrl.compiled_target is not None and ctrl.torque(0.0, q0, qd0).x_d.tolist() == [0.0, 0.12]
    reg = projctl.SetpointController(mech, [0.0, 0.12])
    with pytest.raises(InputError, match="setpoint"):
        reg.setpoint = [0.0, np.nan]
    reg.setpoint = [0.01, 0.12]
    assert reg.torque(0.0, q0, qd0).x_d.tolist() == [0.01, 0.12]
