"""Controllers and the estimator, each against an independent computation."""

from __future__ import annotations

import numpy as np
import pytest

import projctl
from projctl import InputError
from projctl.control import PassiveJointEstimator, reduced_torque, unprojected_torque
from projctl.control.baselines import reduced_basis
from projctl.simulation import Encoder, constrained_acceleration



@pytest.fixture(scope="module")
def paper_runs(paper_setup):
    """Both laws on the paper's experiment, perfect model, 1 kHz, controller seeing the full state."""
    mech, path, q0, qd0 = paper_setup()
    out = {}
    for law in ("paper", "consistent"):
        ctrl = projctl.TrackingController(mech, path, 480, 45, law=law)
        out[law] = projctl.simulate(mech, ctrl, 3.0, 1000.0, q0, qd0, measure="full")
    return out


def test_consistent_law_is_exact_and_paper_law_is_not(paper_runs):
    e_paper = paper_runs["paper"].tracking_error.max()
    e_cons = paper_runs["consistent"].tracking_error.max()
    assert e_cons < 1e-4  # [m]: the discretisation error of the 1 kHz loop
    assert 1e-3 < e_paper < 1e-2  # a few millimetres (notes.md)
    assert e_paper > 10 * e_cons


def test_consistent_law_error_is_the_sampling_error(paper_setup):
    """Doubling the rate shrinks the error (zero-order hold), which a model error would not do."""
    mech, path, q0, qd0 = paper_setup()
    errs = []
    for rate in (500.0, 1000.0, 2000.0):
        ctrl = projctl.TrackingController(mech, path, 480, 45, rate=rate)
        errs.append(projctl.simulate(mech, ctrl, 1.0, rate, q0, qd0, measure="full").tracking_error.max())
    assert errs[0] > 1.6 * errs[1] > 1.6 * 1.6 * errs[2]


def test_commanded_acceleration_is_realised_exactly(paper_setup):
    """docs/theory.md: the plant's acceleration under tau_par equals qdd* and x_dd = a*."""
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, 480, 45, law="consistent")
    st = mech.evaluate(q0, qd0)
    out = ctrl.torque(0.0, q0, qd0)
    tau = np.zeros(4)
    tau[:3] = out.tau_a
    qdd = constrained_acceleration(st, tau)
    qdd_star = ctrl.torque(0.0, st.q, st.qdot).qdd
    np.testing.assert_allclose(qdd, qdd_star, atol=1e-9)
    ts = st.task()
    xd, vd, ad = path(0.0)
    a_star = ad + 45 * (vd - ts.Lambda @ qd0) + 480 * (xd - ts.x)
    np.testing.assert_allclose(ts.Lambda @ qdd + ts.Lambdadot_qdot, a_star, atol=1e-8)


@pytest.mark.parametrize("name", ["aghili-slider", "three-leg", "five-bar", "delta", "stewart"])
def test_projected_equals_reduced_and_beats_unprojected(name):
    mech = projctl.mechanisms.load(name)
    x0 = mech.task_value(mech.home)
    ctrl = projctl.TrackingController(mech, projctl.Constant(x0 + 0.01), 100, 20)
    rng = np.random.default_rng(0)
    proj = mech.projection(mech.home)
    for _ in range(4):
        q = mech.project(mech.home + 0.1 * proj.Z @ rng.standard_normal(proj.d)).q
        q, qdot = mech.project(q, rng.standard_normal(mech.N))
        st = mech.evaluate(q, qdot)
        tau_a = ctrl.torque(0.0, q, qdot).tau_a
        qdd = ctrl.torque(0.0, st.q, st.qdot).qdd
        tau = st.M @ qdd + st.h
        # Reduced (D'Alembert) coordinates: an independent basis from pivoted QR.
        W, _ = reduced_basis(st.A)
        np.testing.assert_allclose(st.A @ W, 0, atol=1e-10)
        np.testing.assert_allclose(tau_a, reduced_torque(st, tau), atol=1e-8)
        un = unprojected_torque(st, tau)
        # Same motion: same tangential part.
        full_un = np.zeros(mech.N)
        full_un[mech.active] = un
        full_pr = np.zeros(mech.N)
        full_pr[mech.active] = tau_a
        np.testing.assert_allclose(st.projection.P @ full_un, st.projection.P @ full_pr, atol=1e-8)
        assert np.linalg.norm(tau_a) <= np.linalg.norm(un) + 1e-10


def test_unprojected_form_produces_the_same_motion(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    runs = {}
    for form in ("projected", "unprojected", "reduced"):
        ctrl = projctl.TrackingController(mech, path, 480, 45, form=form)
        runs[form] = projctl.simulate(mech, ctrl, 0.5, 1000.0, q0, qd0, measure="full")
    # Equal tangential parts at each sample; between samples (zero-order hold) the two held
    # torques act through P(q(t)), which moves, so the sampled motions differ by O(dt).
    np.testing.assert_allclose(runs["unprojected"].q, runs["projected"].q, atol=2e-3)
    for r in runs.values():
        assert r.tracking_error.max() < 1e-4
    np.testing.assert_allclose(runs["reduced"].tau_a, runs["projected"].tau_a, atol=1e-7)
    n_un = np.linalg.norm(runs["unprojected"].tau_a, axis=1)
    n_pr = np.linalg.norm(runs["projected"].tau_a, axis=1)
    assert np.sqrt(np.mean(n_un**2)) > 1.3 * np.sqrt(np.mean(n_pr**2))


def test_setpoint_regulator_converges():
    mech = projctl.mechanisms.load("aghili-slider")
    ctrl = projctl.SetpointController(mech, [-0.10, 0.12], Kp=150, Kd=60)
    res = projctl.simulate(mech, ctrl, 3.0, 1000.0)
    assert res.tracking_error[0] > 0.09
    assert res.tracking_error[-1] < 1e-3
    # Lyapunov function of Theorem 2 (kinetic + K_P potential) decreases overall.
    V = []
    for q, qdot, x in zip(res.q[::100], res.qdot[::100], res.x[::100]):
        M = mech.evaluate(q, qdot).M
        e = x - np.array([-0.10, 0.12])
        V.append(0.5 * qdot @ M @ qdot + 0.5 * 150 * e @ e)
    assert V[-1] < 1e-3 * V[0]


def test_setpoint_law_formula():
    """tau_a of (27) against an independent pinv evaluation."""
    mech = projctl.mechanisms.load("three-leg")
    ctrl = projctl.SetpointController(mech, mech.task_value(mech.home) + 0.02, Kp=80, Kd=9)
    q, qdot = mech.project(mech.home, np.random.default_rng(3).standard_normal(6))
    st = mech.evaluate(q, qdot)
    A = st.A
    P = np.eye(6) - np.linalg.pinv(A) @ A
    L = st.task().Lambda
    e = st.task().x - ctrl.setpoint
    tau_par = -P @ L.T @ (9 * L @ qdot + 80 * e) + P @ st.g
    ref = np.linalg.pinv(P[:, mech.active], rcond=1e-10) @ tau_par  # P1 has rank d = 2 < n
    np.testing.assert_allclose(ctrl.torque(0.0, q, qdot).tau_a, ref, atol=1e-9)


def test_update_with_wrong_initial_estimate_converges(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, 480, 45)
    res = projctl.simulate(mech, ctrl, 0.5, 1000.0, q0, qd0, qhat_p0=q0[3:] + np.deg2rad(5))
    err = res.estimate_error
    assert err[0] == pytest.approx(np.deg2rad(5))
    settle = res.settle_time(err, 1e-4)
    assert settle < 0.1
    assert res.tracking_error[res.t > 0.3].max() < 1e-4


def _encoder_log(paper_setup, duration=1.0):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, 480, 45)
    return mech, projctl.simulate(mech, ctrl, duration, 1000.0, q0, qd0, measure="full")


def test_estimator_exponential_convergence_proposition_1(paper_setup):
    """phi' = W phi decays at the designed rate: log|phi'| has slope about -rate."""
    mech, res = _encoder_log(paper_setup, 0.1)
    est = PassiveJointEstimator(mech, "dynamic", rate=200.0)
    est.reset(res.q[0, :3], res.q[0, 3:] + 0.05)
    phis = []
    for t, q, qdot in zip(res.t, res.q, res.qdot):
        phis.append(np.abs(est.W @ est.update(t, q[:3], qdot[:3]).phi).max())
    phis = np.array(phis)
    # Between 5 ms and 30 ms the residual falls by exp(-rate * 25 ms) up to discretisation.
    ratio = phis[30] / phis[5]
    assert np.exp(-200 * 0.025) * 0.5 < ratio < np.exp(-200 * 0.025) * 2.0


def test_integration_drifts_under_noise_and_dynamic_estimator_does_not(paper_setup):
    mech, res = _encoder_log(paper_setup, 1.0)
    final = {}
    for method in ("integrate", "dynamic", "assemble"):
        est = PassiveJointEstimator(mech, method)
        est.reset(res.q[0, :3], res.q[0, 3:])
        enc = Encoder(resolution=2 * np.pi / 2**16, noise=1e-4, velocity_noise=0.05, seed=1)
        errs = []
        for t, q, qdot in zip(res.t, res.q, res.qdot):
            qa, va = enc.read(q[:3], qdot[:3])
            errs.append(abs(est.update(t, qa, va).q[3] - q[3]))
        final[method] = np.array(errs)
    assert final["dynamic"][-200:].max() < 5e-3
    assert final["assemble"][-200:].max() < 5e-3
    assert final["integrate"][-1] > 3 * final["dynamic"][-200:].max()


def test_model_mismatch_and_quantized_encoders_still_track(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech.perturbed(0.1, seed=2), path, 480, 45)
    res = projctl.simulate(mech, ctrl, 1.0, 1000.0, q0, qd0, encoder=Encoder(resolution=2 * np.pi / 2**18))
    assert res.tracking_error.max() < 5e-3


def test_bounded_allocation_in_the_loop_respects_limits(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    for alloc in ("bounded", "min-max"):
        ctrl = projctl.TrackingController(mech, path, 480, 45, allocation=alloc, torque_limit=3.2)
        res = projctl.simulate(mech, ctrl, 1.0, 1000.0, q0, qd0)
        assert np.abs(res.tau_a).max() <= 3.2
        assert res.tracking_error.max() < 1e-3


def test_update_returns_diagnostics(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, 480, 45, allocation="bounded", torque_limit=3.2)
    ctrl.reset(q0[:3], q0[3:])
    out = ctrl.update(0.0, q0[:3], qd0[:3])
    assert out.tau_a.shape == (3,)
    np.testing.assert_allclose(out.tau_par + out.tau_perp, np.r_[out.tau_a, 0.0], atol=1e-12)
    P = mech.evaluate(q0, qd0).projection.P
    np.testing.assert_allclose(P @ out.tau_perp, 0.0, atol=1e-9)
    assert out.allocation.status in ("ok", "limited")
    assert out.assumption1_margin > 0.5 and out.task_margin > 0


def test_controller_bad_input(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    with pytest.raises(InputError, match="Kp"):
        projctl.TrackingController(mech, path, Kp=-1.0)
    with pytest.raises(InputError, match="Kd"):
        projctl.TrackingController(mech, path, Kd=np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(InputError, match="rate"):
        projctl.TrackingController(mech, path, rate=0.0)
    with pytest.raises(InputError, match="x_d"):
        projctl.TrackingController(mech, projctl.Constant([0.0, 0.1, 0.2]))
    with pytest.raises(InputError, match="torque_limit"):
        projctl.TrackingController(mech, path, allocation="bounded", torque_limit=[1.0, 2.0])
    with pytest.raises(InputError, match="torque_limit"):
        projctl.TrackingController(mech, path, allocation="bounded")
    with pytest.raises(InputError, match="law"):
        projctl.TrackingController(mech, path, law="exact")
    with pytest.raises(InputError, match="setpoint"):
        projctl.SetpointController(mech, [0.1])
    ctrl = projctl.TrackingController(mech, path)
    with pytest.raises(InputError, match="q_a"):
        ctrl.update(0.0, np.zeros(2), np.zeros(3))


@pytest.mark.parametrize("name", ["aghili-slider", "three-leg", "delta", "five-bar", "stewart"])
@pytest.mark.parametrize("law", ["paper", "consistent"])
def test_optimised_step_equals_reference_implementation(name, law):
    """The compiled control step returns the torques of projctl.reference (a pinv per formula)."""
    from projctl.testing import reference

    mech = projctl.mechanisms.load(name)
    x0 = mech.task_value(mech.home)
    traj = projctl.Sinusoid(x0, 0.01, 2.0, 0.3)
    ctrl = projctl.TrackingController(mech, traj, 300, 30, law=law)
    rng = np.random.default_rng(4)
    proj = mech.projection(mech.home)
    for t in (0.0, 0.37):
        q = mech.project(mech.home + 0.1 * proj.Z @ rng.standard_normal(proj.d)).q
        q, qdot = mech.project(q, rng.standard_normal(mech.N))
        st = reference.evaluate(mech, q, qdot)
        xd, vd, ad = traj(t)
        k = xd.size
        ref = reference.tracking_torque(st, None, xd, vd, ad, 300 * np.eye(k), 30 * np.eye(k), law)
        np.testing.assert_allclose(ctrl.torque(t, q, qdot).tau_a, ref, atol=1e-8)


def test_damping_moves_the_torque_towards_no_task_acceleration(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    taus = [projctl.TrackingController(mech, path, 480, 45, damping=lam).torque(0.1, q0, qd0).tau_a
            for lam in (0.0, 1e-3, 0.05, 1e6)]
    exact, small, large, infinite = taus
    np.testing.assert_allclose(small, exact, rtol=1e-2, atol=1e-3)
    assert np.linalg.norm(large - infinite) < np.linalg.norm(exact - infinite)
    with pytest.raises(InputError, match="damping"):
        projctl.TrackingController(mech, path, damping=-1.0)


def test_a_non_finite_law_output_sends_zero_torque(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    # Gains at the edge of the float range overflow: the law's torque is NaN half a second
    # off the path's start.
    ctrl = projctl.TrackingController(mech, path, 1e308, 1e308)
    out = ctrl.torque(0.5, q0, qd0)
    assert not np.all(np.isfinite(out.tau_par))
    np.testing.assert_array_equal(out.tau_a, np.zeros(3))
    assert out.allocation.status == "invalid"


def test_motor_coordinate_task_of_a_fully_actuated_mechanism():
    """x = q_a (n = d): the five-bar tracks a minimum-jerk move of its motors."""
    from projctl.mechanisms import five_bar

    base = five_bar.build()
    mech = projctl.Mechanism(base.model, ["m1", "m2"], base.closures, {"motors": projctl.JointTask((0, 2))},
                             base.home, name="five-bar motors")
    st = mech.evaluate(mech.home, np.ones(4))
    np.testing.assert_array_equal(st.task().Lambda, np.eye(4)[[0, 2]])
    q_a0 = mech.home[mech.active]
    ctrl = projctl.TrackingController(mech, projctl.MinimumJerk(q_a0, q_a0 + [0.2, -0.2], 0.5), 400, 40)
    res = projctl.simulate(mech, ctrl, 0.7)
    np.testing.assert_allclose(res.q[-1, mech.active], q_a0 + [0.2, -0.2], atol=1e-4)


def test_estimator_refuses_time_going_backwards(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    est = PassiveJointEstimator(mech)
    est.reset(q0[:3], q0[3:])
    est.update(0.01, q0[:3], qd0[:3])
    with pytest.raises(InputError, match="must not decrease"):
        est.update(0.0, q0[:3], qd0[:3])
    with pytest.raises(InputError, match="method"):
        PassiveJointEstimator(mech, "kalman")


def test_a_controller_composed_of_objects_is_the_one_of_strings():
    """TrackingController(mech, traj, law=Consistent(...), allocation=Bounded(...)) is the
    controller of the same strings and numbers: the same torques, to the bit."""
    mech = projctl.mechanisms.load("aghili-slider")
    from projctl.apps.motions import default_motion

    motion = default_motion(mech)
    by_name = projctl.TrackingController(mech, motion.trajectory, 300, 30, law="paper", allocation="bounded",
                                         torque_limit=2.0)
    by_object = projctl.TrackingController(mech, motion.trajectory, law=projctl.Paper(Kp=300, Kd=30),
                                           allocation=projctl.Bounded(limit=2.0))
    assert by_object.law == "paper" and by_object.allocation == "bounded"
    np.testing.assert_array_equal(by_object.torque_limit, by_name.torque_limit)
    q, qdot = motion.q0, motion.qdot0
    np.testing.assert_array_equal(by_object.torque(0.1, q, qdot).tau_a, by_name.torque(0.1, q, qdot).tau_a)
    w = projctl.TrackingController(mech, motion.trajectory, allocation=projctl.Weighted([1.0, 2.0, 1.0], limit=5.0))
    assert w.allocation == "weighted" and w.weights.tolist() == [1.0, 2.0, 1.0]
    with pytest.raises(projctl.InputError, match="inside the allocation object"):
        projctl.TrackingController(mech, motion.trajectory, allocation=projctl.Bounded(2.0), torque_limit=3.0)
    with pytest.raises(projctl.InputError, match="allocation must be"):
        projctl.TrackingController(mech, motion.trajectory, allocation=3.2)
