"""The compiled evaluator (projctl.native) against the Python-bindings path, which makes the
same Pinocchio calls through pinocchio's Python module: every quantity, the plant, the
estimator and the fused control step; and its failure modes."""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest

import projctl

import projctl.mechanisms as builtins
from projctl._kernels import dynamics as _dynamics
from projctl.model import native
from projctl.control import PassiveJointEstimator, SetpointController, Sinusoid, TrackingController
from projctl.errors import InputError, NativeError
from projctl.model import Closure, Mechanism
from projctl.simulation.plant import InternalPlant

BUILTINS = projctl.mechanisms.names()



def _pair(fast: Mechanism) -> tuple[Mechanism, Mechanism]:
    """The same mechanism twice: compiled evaluator, Python bindings."""
    slow = pickle.loads(pickle.dumps(fast))
    assert fast.use_native(True), "the compiled evaluator must build on this machine (needs g++)"
    slow.use_native(False)
    assert (fast.backend, slow.backend) == ("native", "python")
    return fast, slow


def _close(a, b, scale=1.0):
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-11 * scale)


@pytest.mark.parametrize("name", BUILTINS + ["weld"])
def test_evaluation_matches_python_bindings(name, off_manifold_state, make_mechanism):
    fast, slow = _pair(make_mechanism(name))
    for seed in range(3):
        q, qdot = off_manifold_state(fast, seed)  # off the manifold: every term nonzero
        a, b = fast.evaluate(q, qdot), slow.evaluate(q, qdot)
        scale = max(1.0, np.abs(b.M).max(), np.abs(b.h).max())
        for attr in ("M", "h", "g", "phi", "A", "Adot_qdot"):
            _close(getattr(a, attr), getattr(b, attr), scale)
        for task in fast.tasks:
            ta, tb = a.task(task), b.task(task)
            _close(ta.x, tb.x)
            _close(ta.Lambda, tb.Lambda)
            _close(ta.Lambdadot_qdot, tb.Lambdadot_qdot, scale)
        for x, y in zip(fast.constraints(q), slow.constraints(q)):
            _close(x, y)
        tau = np.random.default_rng(seed).standard_normal(fast.N)
        _close(fast.evaluator.qdd(q, qdot, tau, 3.0, 5.0), slow.evaluator.qdd(q, qdot, tau, 3.0, 5.0),
               1e3 * scale)


def test_evaluation_is_pinocchio_not_a_second_model(off_manifold_state):
    """Independent of both paths: M, nle, g straight from pinocchio's algorithms."""
    mech = builtins.load("stewart")
    assert mech.backend == "native"
    q, qdot = off_manifold_state(mech, 7)
    st = mech.evaluate(q, qdot)
    data = mech.model.createData()
    M = pin.crba(mech.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(st.M, M, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.h, pin.nonLinearEffects(mech.model, data, q, qdot), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.g, pin.computeGeneralizedGravity(mech.model, data, q), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["aghili-slider", "delta"])
def test_rk4_period_matches_python_plant(name, make_mechanism):
    fast, slow = _pair(make_mechanism(name))
    q0 = fast.home.copy()
    qdot0 = fast.project(q0, np.random.default_rng(1).standard_normal(fast.N))[1]
    pf, ps = InternalPlant(fast), InternalPlant(slow)
    pf.reset(q0, qdot0)
    ps.reset(q0, qdot0)
    tau = np.linspace(-0.5, 0.5, fast.n)
    for _ in range(20):
        ps.observe(next(iter(slow.tasks)))  # the Python path reuses this stage; same numbers
        pf.advance(tau, 1e-3)
        ps.advance(tau, 1e-3)
    np.testing.assert_allclose(pf.state()[0], ps.state()[0], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(pf.state()[1], ps.state()[1], rtol=1e-9, atol=1e-10)
    task = next(iter(fast.tasks))
    for x, y in zip(pf.observe(task), ps.observe(task)):
        _close(x, y)


def test_cholesky_multipliers_equal_projection_form_and_fall_back_on_redundant_closures(off_manifold_state):
    mech = builtins.load("three-leg")
    q, qdot = off_manifold_state(mech, 3)
    st = mech.evaluate(q, qdot)
    tau = np.arange(mech.N, dtype=float)
    a = _dynamics.constrained_qdd(st.M, st.h, tau, st.A, st.Adot_qdot, st.phi, qdot, 2.0, 4.0, mech.rtol)
    b = _dynamics.constrained_qdd_projected(st.M, st.h, tau, st.A, st.Adot_qdot, st.phi, qdot, 2.0, 4.0, mech.rtol)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    # A repeated constraint row: A A^T is singular, the multipliers are not unique, the
    # projection form still gives the (unique) acceleration.
    A2 = np.vstack([st.A, st.A[:1]])
    ad2 = np.append(st.Adot_qdot, st.Adot_qdot[0])
    phi2 = np.append(st.phi, st.phi[0])
    c = _dynamics.constrained_qdd(st.M, st.h, tau, A2, ad2, phi2, qdot, 2.0, 4.0, mech.rtol)
    np.testing.assert_allclose(c, b, rtol=1e-8, atol=1e-8)


def _controllers(mech: Mechanism):
    path = Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
    yield TrackingController(mech, path, law="consistent")
    yield TrackingController(mech, path, law="paper", allocation="bounded", torque_limit=3.2)
    yield SetpointController(mech, [0.05, 0.12])
    yield TrackingController(mech, path, estimator=PassiveJointEstimator(mech, "integrate"))
    yield TrackingController(mech, path, law="consistent", allocation="bounded", torque_limit=1.0)  # clipped
    # A finite target at the edge of the float range: K_P e = +inf, K_D e_dot = -inf, so the law's
    # torque is NaN: "invalid", zero torque.
    yield TrackingController(mech, lambda t: (np.array([1e308, 0.12]), np.array([-1e308, 0.0]), np.zeros(2)))


def test_fused_update_equals_estimator_then_step():
    mech = builtins.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    seen = set()
    for fused, plain in zip(_controllers(mech), _controllers(mech)):
        plain.fused = False  # estimator.update, then step(): the unfused path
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


def test_python_path_when_disabled(monkeypatch):
    monkeypatch.setenv("PROJCTL_NATIVE", "0")
    mech = builtins.load("five-bar")
    assert mech.backend == "python"
    assert mech.evaluator.handle is None


def test_model_is_copied_and_use_native_refreshes_it(off_manifold_state):
    mech = builtins.load("aghili-slider")
    q, qdot = off_manifold_state(mech, 0)
    before = mech.evaluate(q, qdot).M.copy()
    mech.model.inertias[2] = pin.Inertia(2.0 * mech.model.inertias[2].mass, mech.model.inertias[2].lever,
                                         2.0 * mech.model.inertias[2].inertia)
    np.testing.assert_array_equal(mech.evaluate(q, qdot).M, before)  # the evaluator holds a copy
    assert mech.use_native(True)
    after = mech.evaluate(q, qdot).M
    mech.use_native(False)
    np.testing.assert_allclose(after, mech.evaluate(q, qdot).M, rtol=1e-12)
    assert not np.allclose(after, before)


def test_pickled_mechanism_makes_its_own_evaluator(off_manifold_state):
    mech = builtins.load("five-bar")
    q, qdot = off_manifold_state(mech, 1)
    mech.evaluate(q, qdot)
    copy = pickle.loads(pickle.dumps(mech))
    assert copy.backend == "native" and copy.evaluator is not mech.evaluator
    np.testing.assert_array_equal(copy.evaluate(q, qdot).A, mech.evaluate(q, qdot).A)


def test_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("CXX", "no-such-compiler-xyz")
    with pytest.raises(NativeError, match="CXX"):
        native.build()


def test_bad_frame_index_is_refused():
    model = builtins.load("five-bar").model
    with pytest.raises(NativeError, match="frame index"):
        native.Evaluator(model, [0, model.nframes + 3])


def test_closure_to_world_and_between_frames_both_native(off_manifold_state):
    """A world-target closure and a frame-to-frame one in the same mechanism."""
    mech = builtins.load("aghili-slider")
    closures = list(mech.closures) + [Closure("A", "q4_tip", translation=(2,))]
    m2 = Mechanism(mech.model, [mech.coordinate_names[i] for i in mech.active], closures, tasks=mech.tasks,
                   home=mech.home)
    slow = Mechanism(mech.model, [mech.coordinate_names[i] for i in mech.active], closures, tasks=mech.tasks,
                     home=mech.home)
    slow.use_native(False)
    q, qdot = off_manifold_state(m2, 4)
    a, b = m2.evaluate(q, qdot), slow.evaluate(q, qdot)
    _close(a.A, b.A)
    _close(a.Adot_qdot, b.Adot_qdot)


def test_fused_update_refuses_bad_readings_and_keeps_its_state():
    mech = builtins.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    ctrl = TrackingController(mech, Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9))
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


def test_build_into_a_fresh_cache_directory(tmp_path, monkeypatch):
    """The route a fresh machine takes: compile into the cache, then load (about 20 s)."""
    import ctypes

    monkeypatch.setenv("PROJCTL_CACHE_DIR", str(tmp_path / "cache"))
    path = native.build()
    assert path.is_file() and path.parent == tmp_path / "cache"
    assert native.build() == path  # cached: no second compilation
    lib = ctypes.CDLL(str(path))
    assert lib.projctl_evaluate and lib.projctl_evaluator_new


def test_simulation_is_the_same_on_both_paths():
    """End to end: the fused step and compiled RK4 period against the Python-bindings path."""
    from projctl.simulation import simulate

    fast = builtins.load("aghili-slider")
    slow = pickle.loads(pickle.dumps(fast))
    slow.use_native(False)
    path = Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
    q0, qd0 = fast.initial_state()
    runs = [simulate(m, TrackingController(m, path), 0.2, q0=q0, qdot0=qd0, qhat_p0=q0[m.passive] + 0.02)
            for m in (fast, slow)]
    for key in ("q", "qdot", "qhat_p", "tau_a", "x", "phi"):
        np.testing.assert_allclose(getattr(runs[0], key), getattr(runs[1], key), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("case", ["consistent", "paper", "setpoint", "perturbed"])
def test_compiled_loop_equals_python_loop(case):
    """simulate's compiled loop against its Python loop (the same run with a progress bar,
    which the compiled loop does not draw), log entry by log entry."""
    from projctl.simulation import simulate

    mech = builtins.load("aghili-slider")
    cmech = mech.perturbed(0.1) if case == "perturbed" else mech
    path = Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
    q0, qd0 = mech.initial_state()

    def controller():
        if case == "setpoint":
            return SetpointController(cmech, [0.05, 0.12])
        return TrackingController(cmech, path, law="paper" if case == "paper" else "consistent")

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
    path = Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
    q0, qd0 = mech.initial_state()
    stops = []
    for progress in (False, True):
        ctrl = TrackingController(mech, path, Kp=1e9, Kd=1e5)  # far too stiff for 1 kHz: it diverges
        with pytest.raises(SimulationError, match="diverged") as info:
            simulate(mech, ctrl, 1.0, q0=q0, qdot0=qd0, progress=progress, divergence=1e3)
        stops.append(info.value.results)
    assert [r.meta["loop"] for r in stops] == ["compiled", "python"]
    assert len(stops[0]) == len(stops[1]) > 0
    np.testing.assert_allclose(stops[0].q, stops[1].q, rtol=1e-8, atol=1e-10)
