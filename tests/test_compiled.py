"""The compiled core end to end: its evaluation is Pinocchio's, its RK4 period is an RK4 of
the KKT dynamics written in numpy, its fused step equals the estimator followed by the law,
its loop equals the Python loop entry by entry, and its failure modes."""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest


import projctl.mechanisms as builtins
from projctl import _core
from projctl.control import PassiveJointEstimator, SetpointController, Sinusoid, TrackingController
from projctl.errors import InputError
from projctl.model import Closure, Mechanism
from projctl.simulation.plant import InternalPlant, PlantSettings
from projctl.testing import reference

PATH = Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)


def test_evaluation_is_pinocchio_not_a_second_model(off_manifold_state):
    """M, nle, g straight from Pinocchio's algorithms through its Python bindings."""
    mech = builtins.load("stewart")
    q, qdot = off_manifold_state(mech, 7)
    st = mech.evaluate(q, qdot)
    data = mech.model.createData()
    M = pin.crba(mech.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(st.M, M, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.h, pin.nonLinearEffects(mech.model, data, q, qdot), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.g, pin.computeGeneralizedGravity(mech.model, data, q), rtol=1e-12, atol=1e-12)


def _kkt_qdd(mech, q, qdot, tau, alpha, beta):
    """q_dd from the reference evaluation and one KKT solve (numpy), Baumgarte terms included."""
    st = reference.evaluate(mech, q, qdot)
    r = st.A.shape[0]
    K = np.block([[st.M, -st.A.T], [st.A, np.zeros((r, r))]])
    rhs = np.concatenate([tau - st.h, -st.Adot_qdot - 2 * alpha * st.A @ qdot - beta**2 * st.phi])
    return np.linalg.solve(K, rhs)[: mech.N]


@pytest.mark.parametrize("name", ["aghili-slider", "delta"])
def test_rk4_period_is_rk4_of_the_kkt_dynamics(name):
    mech = builtins.load(name)
    q = mech.home.copy()
    qdot = mech.project(q, np.random.default_rng(1).standard_normal(mech.N))[1]
    plant = InternalPlant(mech, PlantSettings(alpha=3.0, beta=5.0))
    plant.reset(q, qdot)
    tau_a = np.linspace(-0.5, 0.5, mech.n)
    tau = np.zeros(mech.N)
    tau[mech.active] = tau_a
    h = 1e-3
    for _ in range(20):
        plant.advance(tau_a, h)
        f = lambda q, v: _kkt_qdd(mech, q, v, tau, 3.0, 5.0)  # noqa: E731
        a1 = f(q, qdot)
        a2 = f(q + h / 2 * qdot, qdot + h / 2 * a1)
        a3 = f(q + h / 2 * (qdot + h / 2 * a1), qdot + h / 2 * a2)
        a4 = f(q + h * (qdot + h / 2 * a2), qdot + h * a3)
        v2, v3, v4 = qdot + h / 2 * a1, qdot + h / 2 * a2, qdot + h * a3
        q, qdot = q + h / 6 * (qdot + 2 * v2 + 2 * v3 + v4), qdot + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    np.testing.assert_allclose(plant.state()[0], q, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(plant.state()[1], qdot, rtol=1e-9, atol=1e-10)
    task = next(iter(mech.tasks))
    np.testing.assert_allclose(plant.observe(task)[0], mech.task_value(q, task), atol=1e-11)


def test_cholesky_multipliers_equal_projection_form_and_fall_back_on_redundant_closures(off_manifold_state):
    mech = builtins.load("three-leg")
    q, qdot = off_manifold_state(mech, 3)
    st = mech.evaluate(q, qdot)
    tau = np.arange(mech.N, dtype=float)
    args = (2.0, 4.0, mech.rtol)
    a = _core.constrained_qdd(st.M, st.h, tau, st.A, st.Adot_qdot, st.phi, qdot, *args)
    b = _core.testing.constrained_qdd_projected(st.M, st.h, tau, st.A, st.Adot_qdot, st.phi, qdot, *args)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    # A repeated constraint row: A A^T is singular, the multipliers are not unique, the
    # projection form still gives the (unique) acceleration.
    A2 = np.vstack([st.A, st.A[:1]])
    ad2 = np.append(st.Adot_qdot, st.Adot_qdot[0])
    phi2 = np.append(st.phi, st.phi[0])
    c = _core.constrained_qdd(st.M, st.h, tau, A2, ad2, phi2, qdot, *args)
    np.testing.assert_allclose(c, b, rtol=1e-8, atol=1e-8)


def _controllers(mech: Mechanism):
    yield TrackingController(mech, PATH, law="consistent")
    yield TrackingController(mech, PATH, law="paper", allocation="bounded", torque_limit=3.2)
    yield SetpointController(mech, [0.05, 0.12])
    yield TrackingController(mech, PATH, estimator=PassiveJointEstimator(mech, "integrate"))
    yield TrackingController(mech, PATH, law="consistent", allocation="bounded", torque_limit=1.0)  # clipped
    # A finite target at the edge of the float range: K_P e = +inf, K_D e_dot = -inf, so the law's
    # torque is NaN: "invalid", zero torque.
    yield TrackingController(mech, lambda t: (np.array([1e308, 0.12]), np.array([-1e308, 0.0]), np.zeros(2)))


def test_fused_update_equals_estimator_then_step():
    mech = builtins.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    seen = set()
    for fused, plain in zip(_controllers(mech), _controllers(mech)):
        plain.fused = False  # estimator.update, then the law from the full state: the unfused path
        assert plain.compiled_step() is None
        assert fused.compiled_step() is not None
        for c in (fused, plain):
            c.reset(q0[mech.active], q0[mech.passive] + 0.03)  # a wrong estimate: the estimator works
        rng = np.random.default_rng(0)
        for i in range(30):
            qa = q0[mech.active] + 0.01 * rng.standard_normal(mech.n)
            va = qd0[mech.active] + 0.1 * rng.standard_normal(mech.n)
            a, b = fused.update(i * 1e-3, qa, va), plain.update(i * 1e-3, qa, va)
            np.testing.assert_allclose(a.tau_a, b.tau_a, rtol=1e-10, atol=1e-11)
            np.testing.assert_allclose(a.q, b.q, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(a.qdot, b.qdot, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(a.phi, b.phi, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(a.tau_perp, b.tau_perp, rtol=1e-10, atol=1e-11)
            assert a.status == b.status
            seen.add(a.status)
            if a.status != "invalid":
                assert a.task_margin == pytest.approx(b.task_margin, rel=1e-10)
    # The compiled and the Python path agree on every status a step can have here.
    assert seen == {"ok", "limited", "clipped", "invalid"}


def test_model_is_copied_and_reload_refreshes_it(off_manifold_state):
    mech = builtins.load("aghili-slider")
    q, qdot = off_manifold_state(mech, 0)
    before = mech.evaluate(q, qdot).M.copy()
    mech.model.inertias[2] = pin.Inertia(2.0 * mech.model.inertias[2].mass, mech.model.inertias[2].lever,
                                         2.0 * mech.model.inertias[2].inertia)
    np.testing.assert_array_equal(mech.evaluate(q, qdot).M, before)  # the evaluator holds a copy
    mech.reload()
    after = mech.evaluate(q, qdot).M
    assert not np.allclose(after, before)
    np.testing.assert_allclose(after, reference.evaluate(mech, q, qdot).M, rtol=1e-12, atol=1e-12)


def test_pickled_mechanism_makes_its_own_evaluator(off_manifold_state):
    mech = builtins.load("five-bar")
    q, qdot = off_manifold_state(mech, 1)
    mech.evaluate(q, qdot)
    copy = pickle.loads(pickle.dumps(mech))
    assert copy.evaluator is not mech.evaluator
    np.testing.assert_array_equal(copy.evaluate(q, qdot).A, mech.evaluate(q, qdot).A)


def test_bad_plans_are_refused_by_the_core():
    model = builtins.load("five-bar").model
    none = (np.zeros((0, 8), dtype=np.int64), np.zeros((0, 9)), np.zeros((0, 9)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="frame index"):
        _core.Evaluator(model.saveToString(), [0, model.nframes + 3], *none, [0, 2, 0, 0, 0, 0])
    one = (np.array([[0, 5, 3, 0, 0, 0, 0, 0]]), np.zeros((1, 9)), np.zeros((1, 9)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="frame map"):
        _core.Evaluator(model.saveToString(), [0], *one, [1, 1, 1, 1, 3, 3])


def test_closure_to_world_and_between_frames(off_manifold_state):
    """A world-target closure and a frame-to-frame one in the same mechanism, against the reference."""
    mech = builtins.load("aghili-slider")
    closures = list(mech.closures) + [Closure("A", "q4_tip", translation=(2,))]
    m2 = Mechanism(mech.model, [mech.coordinate_names[i] for i in mech.active], closures, tasks=mech.tasks,
                   home=mech.home)
    q, qdot = off_manifold_state(m2, 4)
    a, b = m2.evaluate(q, qdot), reference.evaluate(m2, q, qdot)
    np.testing.assert_allclose(a.A, b.A, atol=1e-11)
    np.testing.assert_allclose(a.Adot_qdot, b.Adot_qdot, atol=1e-11)


def test_fused_update_refuses_bad_readings_and_keeps_its_state():
    mech = builtins.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    ctrl = TrackingController(mech, PATH)
    ctrl.reset(q0[mech.active], q0[mech.passive])
    qa, va = q0[mech.active], qd0[mech.active]
    ctrl.update(0.0, qa, va)
    qhat = ctrl.estimator.qhat.copy()
    bad = qa.copy()
    bad[1] = np.nan
    with pytest.raises(InputError, match="q_a"):
        ctrl.update(0.001, bad, va)
    with pytest.raises(InputError, match="qdot_a"):
        ctrl.update(0.001, qa, np.zeros(2))
    with pytest.raises(InputError, match="q_a"):
        ctrl.update(0.001, [1.0, 2.0], va)
    np.testing.assert_array_equal(ctrl.estimator.qhat, qhat)
    out = ctrl.update(0.001, qa.tolist(), va)  # a list is accepted and converted
    assert np.isfinite(out.tau_a).all()
    out = ctrl.update(0.002, qa[::-1][::-1].copy()[::1], va[::1])  # strided views are fine too
    assert np.isfinite(out.tau_a).all()


def test_the_first_update_after_construction_is_fast():
    """No compilation, no cache load at the first step: construction does the setup."""
    import time

    mech = builtins.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    ctrl = TrackingController(mech, PATH)
    start = time.perf_counter()
    ctrl.update(0.0, q0[mech.active], qd0[mech.active])
    first = time.perf_counter() - start
    # not a timing test of the step (that is benchmarks' job): a compilation would take seconds
    assert first < 0.05


@pytest.mark.parametrize("case", ["consistent", "paper", "setpoint", "perturbed"])
def test_compiled_loop_equals_python_loop(case):
    """simulate's compiled loop against its Python loop (the same run with a progress bar,
    which the compiled loop does not draw), log entry by log entry."""
    from projctl.simulation import simulate

    mech = builtins.load("aghili-slider")
    cmech = mech.perturbed(0.1) if case == "perturbed" else mech
    q0, qd0 = mech.initial_state()

    def controller():
        if case == "setpoint":
            return SetpointController(cmech, [0.05, 0.12])
        return TrackingController(cmech, PATH, law="paper" if case == "paper" else "consistent")

    fast_ctrl, slow_ctrl = controller(), controller()
    fast = simulate(mech, fast_ctrl, 0.3, q0=q0, qdot0=qd0, qhat_p0=q0[mech.passive] + 0.02)
    slow = simulate(mech, slow_ctrl, 0.3, q0=q0, qdot0=qd0, qhat_p0=q0[mech.passive] + 0.02, progress=True)
    assert (fast.meta["loop"], slow.meta["loop"]) == ("compiled", "python")
    for key in ("t", "q", "qdot", "qhat_p", "tau_a", "x", "x_d", "phi", "tau_par_norm", "tangential_error",
                "assumption1_margin", "actuation_margin", "task_margin"):
        np.testing.assert_allclose(getattr(fast, key), getattr(slow, key), rtol=1e-10, atol=1e-12, err_msg=key)
    assert list(fast.status) == list(slow.status)
    np.testing.assert_allclose(fast_ctrl.estimator.qhat, slow_ctrl.estimator.qhat, rtol=1e-12, atol=1e-14)
    assert fast_ctrl.estimator.t == slow_ctrl.estimator.t


def test_compiled_loop_reports_divergence_like_the_python_loop():
    from projctl.errors import SimulationError
    from projctl.simulation import simulate

    mech = builtins.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    stops = []
    for progress in (False, True):
        ctrl = TrackingController(mech, PATH, Kp=1e9, Kd=1e5)  # far too stiff for 1 kHz: it diverges
        with pytest.raises(SimulationError, match="diverged") as info:
            simulate(mech, ctrl, 1.0, q0=q0, qdot0=qd0, progress=progress, divergence=1e3)
        stops.append(info.value.results)
    assert [r.meta["loop"] for r in stops] == ["compiled", "python"]
    assert len(stops[0]) == len(stops[1]) > 0
    np.testing.assert_allclose(stops[0].q, stops[1].q, rtol=1e-8, atol=1e-10)


def test_a_joint_task_takes_the_compiled_step(off_manifold_state):
    """x = q_a (a robot file's default task) as coordinate maps of the plan: the evaluated task
    is the selection of the motor coordinates (the reference's own joint task), and the
    compiled step gives the Python step's torques."""
    from projctl.control import Constant
    from projctl.model.frames import JointTask

    five = builtins.load("five-bar")
    mech = Mechanism(five.model, list(five.active), five.closures, {"motors": JointTask(tuple(five.active))},
                     five.home, name="five-bar, motors")
    q, qdot = off_manifold_state(mech, 1)
    ours, ref = mech.evaluate(q, qdot).task("motors"), reference.evaluate(mech, q, qdot).task("motors")
    np.testing.assert_array_equal(ours.x, ref.x)
    np.testing.assert_array_equal(ours.Lambda, ref.Lambda)
    np.testing.assert_array_equal(ours.Lambdadot_qdot, np.zeros(mech.n))
    x0 = mech.task_value(mech.home)
    fused = TrackingController(mech, Constant(x0 + 0.01), 400, 40)
    plain = TrackingController(mech, Constant(x0 + 0.01), 400, 40)
    plain.fused = False
    assert fused.compiled_step() is not None and plain.compiled_step() is None
    rng = np.random.default_rng(2)
    for i in range(20):
        qa = mech.home[mech.active] + 0.01 * rng.standard_normal(mech.n)
        va = 0.1 * rng.standard_normal(mech.n)
        a, b = fused.update(i * 1e-3, qa, va), plain.update(i * 1e-3, qa, va)
        np.testing.assert_allclose(a.tau_a, b.tau_a, rtol=1e-10, atol=1e-11)
        assert a.status == b.status
