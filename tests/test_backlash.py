"""Backlash avoidance (simulation/backlash.py, control/preload.py): the dead zone, the measures,
the sign schedules, and the preload allocation along real paths of the built-ins."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import projctl
from projctl import InputError
from projctl.apps.motions import default_motion
from projctl.control import TrackingController
from projctl.control.preload import PreloadSchedule
from projctl.core.allocation import Preload
from projctl.simulation import simulate
from projctl.simulation.backlash import DeadZone, _viterbi, plan_preload, time_in_band, zero_crossings


def test_dead_zone_closed_form():
    dz = DeadZone(0.1)
    np.testing.assert_array_equal(dz.apply(np.array([0.05, -0.099, 0.1, -0.3, 0.0])), [0.0, 0.0, 0.1, -0.3, 0.0])
    per_motor = DeadZone((0.1, 0.5))
    np.testing.assert_array_equal(per_motor.apply(np.array([0.2, 0.2])), [0.2, 0.0])
    for bad in (-0.1, float("nan"), "x"):
        with pytest.raises(InputError, match="band"):
            DeadZone(bad)
    with pytest.raises(InputError, match="one per motor"):
        per_motor.apply(np.zeros(3))


def test_crossings_and_time_in_band_by_hand():
    tau = np.array([[1.0, 0.5], [-1.0, 0.5], [0.0, 0.05], [-2.0, -0.5], [3.0, 0.0]])
    # Motor 1: + - (0 skipped) - + : two changes; motor 2: + + + - (0 skipped): one.
    np.testing.assert_array_equal(zero_crossings(tau), [2, 1])
    np.testing.assert_allclose(time_in_band(tau, 0.1, 0.01), [0.01, 0.02])


def test_schedule_lookup_and_switches():
    sched = PreloadSchedule.checked([0.0, 1.0, 2.5], [[1, 1], [1, -1], [-1, -1]], 0.2, 2)
    assert sched.at(-1.0).signs.tolist() == [1, 1]
    assert sched.at(0.99).signs.tolist() == [1, 1]
    assert sched.at(1.0).signs.tolist() == [1, -1]
    assert sched.at(9.0).signs.tolist() == [-1, -1]
    np.testing.assert_array_equal(sched.switches, [1, 1])
    with pytest.raises(InputError, match="increasing"):
        PreloadSchedule.checked([0.0, 0.0], [[1, 1], [1, 1]], 0.2, 2)
    with pytest.raises(InputError, match="2 x 2"):
        PreloadSchedule.checked([0.0, 1.0], [[1, 1]], 0.2, 2)


def test_viterbi_is_the_optimum_of_its_objective():
    """Against brute force over every sequence of patterns on small random instances."""
    rng = np.random.default_rng(11)
    patterns = np.array(list(itertools.product((1.0, -1.0), repeat=2)))
    for _ in range(20):
        S = 5
        ok = rng.random((S, 4)) < 0.5
        cost = rng.random((S, 4))
        path = _viterbi(ok, cost, patterns)

        def objective(seq):
            band = sum(not ok[s, p] for s, p in enumerate(seq))
            changes = sum(int((patterns[a] != patterns[b]).sum()) for a, b in zip(seq, seq[1:]))
            return band, changes, sum(cost[s, p] for s, p in enumerate(seq))

        best = min(itertools.product(range(4), repeat=S), key=objective)
        assert objective(tuple(path))[:2] == objective(best)[:2]
        assert objective(tuple(path))[2] == pytest.approx(objective(best)[2], rel=1e-9)


@pytest.fixture(scope="module")
def four_rrr_runs():
    mech = projctl.mechanisms.load("four-rrr")
    motion = default_motion(mech)

    def ctrl(**kw):
        return TrackingController(mech, motion.trajectory, Kp=400, Kd=40, **kw)

    base = ctrl()
    plain = simulate(mech, base, 3.0, q0=motion.q0, qdot0=motion.qdot0)
    plan = plan_preload(base, plain, 0.1, samples=600)
    pre_ctrl = ctrl(allocation="preload", preload=plan.schedule)
    pre = simulate(mech, pre_ctrl, 3.0, q0=motion.q0, qdot0=motion.qdot0)
    return mech, motion, ctrl, base, plain, plan, pre_ctrl, pre


def test_four_rrr_min_norm_crosses_zero_and_preload_does_not(four_rrr_runs):
    mech, _, _, base, plain, plan, pre_ctrl, pre = four_rrr_runs
    assert mech.n == 4 and mech.projection(mech.home).d == 3
    # The default path is one on which every motor's minimum-norm torque changes sign.
    assert np.all(zero_crossings(plain.tau_a) >= 2)
    assert plan.backlash_free and plan.search == "exhaustive"
    signs = plan.schedule.preloads[0].signs
    assert np.all(zero_crossings(pre.tau_a) == 0)
    assert np.all(signs * pre.tau_a >= 0.1 - 1e-12)  # the floor, at every step
    assert np.all(np.abs(pre.tau_a) <= mech.torque_limit)
    assert set(pre.status) == {"ok"}


def test_preload_changes_the_torque_not_the_motion(four_rrr_runs):
    mech, _, _, base, plain, plan, pre_ctrl, pre = four_rrr_runs
    # At logged states the two allocations differ by an internal torque: P1 (tau_pre - tau_min) = 0.
    for i in range(0, plain.t.size, 250):
        q, qdot = pre.q[i], pre.qdot[i]
        a = pre_ctrl.torque(pre.t[i], q, qdot)
        b = base.torque(pre.t[i], q, qdot)
        proj = mech.projection(q)
        np.testing.assert_allclose(proj.P1 @ (a.tau_a - b.tau_a), 0.0, atol=1e-9)
        np.testing.assert_allclose(proj.P1 @ a.tau_a, proj.P @ a.tau_par, atol=1e-9)
    # Along the run the motion differs only by the sampling: a held internal torque leaks a
    # tangential part as P moves within a period, O(dt); here below 1 % of the tracking error.
    err = np.abs(plain.x - plain.x_d).max()
    assert np.abs(pre.x - plain.x).max() < 0.01 * err


def test_the_dead_zone_costs_min_norm_and_not_preload(four_rrr_runs):
    mech, motion, ctrl, _, plain, plan, _, pre = four_rrr_runs
    dz = DeadZone(0.1)
    pre_dz = simulate(mech, ctrl(allocation="preload", preload=plan.schedule), 3.0, q0=motion.q0,
                      qdot0=motion.qdot0, transmission=dz)
    plain_dz = simulate(mech, ctrl(), 3.0, q0=motion.q0, qdot0=motion.qdot0, transmission=dz)
    # No preloaded torque is inside the band: the dead zone changes nothing, to the bit.
    np.testing.assert_array_equal(pre_dz.tau_a, pre.tau_a)
    np.testing.assert_array_equal(pre_dz.q, pre.q)
    # The minimum-norm torques lose what falls in the band: the error grows.
    assert np.abs(plain_dz.x - plain_dz.x_d).max() > 2.0 * np.abs(plain.x - plain.x_d).max()


def test_slider_schedule_crosses_only_where_planned():
    """The paper's slider (redundancy one along the path): no single pattern fits the whole
    path, so the schedule switches; the run crosses zero where, and only where, it planned to."""
    mech = projctl.mechanisms.load("aghili-slider")
    motion = default_motion(mech)
    ctrl = TrackingController(mech, motion.trajectory, Kp=400, Kd=40, torque_limit=5.0)
    plain = simulate(mech, ctrl, 3.0, q0=motion.q0, qdot0=motion.qdot0)
    plan = plan_preload(ctrl, plain, 0.05)
    assert not plan.backlash_free and len(plan.schedule.preloads) > 1
    pre = simulate(mech, TrackingController(mech, motion.trajectory, Kp=400, Kd=40, torque_limit=5.0,
                                            allocation="preload", preload=plan.schedule),
                   3.0, q0=motion.q0, qdot0=motion.qdot0)
    np.testing.assert_array_equal(zero_crossings(pre.tau_a), plan.crossings)
    assert zero_crossings(pre.tau_a).sum() < zero_crossings(plain.tau_a).sum()
    assert time_in_band(pre.tau_a, 0.05, 1e-3).sum() < time_in_band(plain.tau_a, 0.05, 1e-3).sum()
    assert np.all(np.abs(pre.tau_a) <= 5.0)


def test_controller_preload_settings_are_checked():
    mech = projctl.mechanisms.load("three-leg")
    traj = default_motion(mech).trajectory
    with pytest.raises(InputError, match="needs torque_limit"):
        TrackingController(mech, traj, allocation="preload", preload=([1, 1, 1], 0.1))
    with pytest.raises(InputError, match="needs preload"):
        TrackingController(mech, traj, allocation="preload", torque_limit=3.0)
    with pytest.raises(InputError, match="below the torque limits"):
        TrackingController(mech, traj, allocation="preload", torque_limit=3.0, preload=([1, 1, 1], 4.0))
    c = TrackingController(mech, traj, allocation="preload", torque_limit=3.0,
                           preload=Preload.checked([1, -1, 1], 0.1, 3))
    with pytest.raises(InputError, match="must exceed the preload floor"):
        c.torque_limit = 0.05
    with pytest.raises(InputError, match="weights"):
        c.weights = [1.0, -1.0, 1.0]
    with pytest.raises(InputError, match="preload must be"):
        c.preload = "up"
    with pytest.raises(InputError, match="torque_limit"):
        plan_preload(TrackingController(mech, traj), simulate(mech, TrackingController(mech, traj), 0.01), 0.1)
