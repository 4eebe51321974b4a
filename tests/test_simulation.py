"""Constrained forward dynamics against the Lagrange-multiplier (KKT) solution, and the loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import projctl
from projctl import InputError, SimulationError
from projctl.model.files import load_robot
from projctl.simulation import PlantSettings, constrained_acceleration



@pytest.mark.parametrize("name", ["aghili-slider", "three-leg", "delta", "five-bar"])
def test_forward_dynamics_matches_pinocchio_kkt(name, on_manifold_state):
    mech = projctl.mechanisms.load(name)
    rng = np.random.default_rng(0)
    for seed in range(3):
        q, qdot = on_manifold_state(mech, seed)
        tau = np.zeros(mech.N)
        tau[mech.active] = rng.standard_normal(mech.n)
        st = mech.evaluate(q, qdot)
        qdd = constrained_acceleration(st, tau)
        data = mech.model.createData()
        # Pinocchio solves M qdd + h = tau + J^T lambda, J qdd + drift = 0.
        qdd_kkt = pin.forwardDynamics(mech.model, data, q, qdot, tau, st.A, st.Adot_qdot, 0.0)
        np.testing.assert_allclose(qdd, qdd_kkt, atol=1e-8)
        np.testing.assert_allclose(st.A @ qdd, -st.Adot_qdot, atol=1e-9)


def test_forward_dynamics_with_dependent_rows(on_manifold_state, models_dir):
    """A 6-D weld of a planar loop: rank A = 3 < r = 6; KKT solved by least squares instead."""
    mech = load_robot(models_dir / "5bar_linkage")
    q, qdot = on_manifold_state(mech, 1)
    st = mech.evaluate(q, qdot)
    assert st.projection.rank < st.projection.r
    tau = np.zeros(mech.N)
    tau[mech.active] = [0.3, -0.2]
    qdd = constrained_acceleration(st, tau)
    K = np.block([[st.M, -st.A.T], [st.A, np.zeros((mech.r, mech.r))]])
    sol = np.linalg.lstsq(K, np.concatenate([tau - st.h, -st.Adot_qdot]), rcond=1e-12)[0]
    np.testing.assert_allclose(qdd, sol[: mech.N], atol=1e-8)


def test_long_run_constraint_drift_stays_bounded(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, 480, 45, rate=500.0)
    res = projctl.simulate(mech, ctrl, 8.0, 500.0, q0, qd0)
    assert np.abs(res.phi).max() < 1e-8
    # no growth: the last second is no worse than 10x the first
    first = np.abs(res.phi[res.t < 1]).max()
    last = np.abs(res.phi[res.t > 7]).max()
    assert last < 10 * first + 1e-12


def test_adaptive_integration_agrees_with_rk4(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    runs = []
    for settings in (PlantSettings(substeps=2), PlantSettings(adaptive=True)):
        ctrl = projctl.TrackingController(mech, path, 480, 45)
        runs.append(projctl.simulate(mech, ctrl, 0.3, 1000.0, q0, qd0, settings=settings, measure="full"))
    np.testing.assert_allclose(runs[0].x, runs[1].x, atol=1e-8)


def test_results_save(tmp_path, paper_setup):
    mech, path, q0, qd0 = paper_setup()
    res = projctl.simulate(mech, projctl.TrackingController(mech, path), 0.05, 1000.0, q0, qd0)
    f = res.save_npz(tmp_path / "a.npz")
    loaded = projctl.Results.load_npz(f)
    np.testing.assert_array_equal(loaded["tau_a"], res.tau_a)
    c = res.save_csv(tmp_path / "a.csv")
    rows = c.read_text().splitlines()
    assert len(rows) == len(res) + 1
    assert "tau_a_2" in rows[0].split(",")
    np.testing.assert_allclose(float(rows[1].split(",")[rows[0].split(",").index("q_3")]), res.q[0, 3])


def test_divergence_keeps_partial_log(paper_setup):
    mech, path, q0, qd0 = paper_setup()

    class Runaway:
        """A plant that blows up after a few steps."""

        name = "runaway"

        def reset(self, q, qdot):
            self.q, self.qdot, self.k = q.copy(), qdot.copy(), 0

        def advance(self, tau, dt):
            self.k += 1
            if self.k > 5:
                self.qdot = self.qdot * np.nan

        def state(self):
            return self.q.copy(), self.qdot.copy()

    ctrl = projctl.TrackingController(mech, path)
    with pytest.raises(SimulationError, match="diverged") as info:
        projctl.simulate(mech, ctrl, 1.0, 1000.0, q0, qd0, plant=Runaway())
    assert len(info.value.results) == 6


def test_loop_bad_input(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path)
    with pytest.raises(InputError, match="rate"):
        projctl.simulate(mech, ctrl, 1.0, rate=0.0, q0=q0, qdot0=qd0)
    with pytest.raises(InputError, match="off the constraint manifold"):
        projctl.simulate(mech, ctrl, 1.0, q0=q0 + 0.01, qdot0=qd0)
    with pytest.raises(InputError, match="off the constraint manifold"):
        projctl.simulate(mech, ctrl, 1.0, q0=q0, qdot0=qd0 + 1.0)
    with pytest.raises(InputError, match="plant"):
        projctl.simulate(mech, ctrl, 1.0, q0=q0, qdot0=qd0, plant="bullet")


def test_every_trajectory_reaches_the_compiled_loop(paper_setup):
    """A user's own trajectory type with a compiled form, and a plain Python callable (sampled at
    the control instants before the loop), both run in the compiled loop with the numbers of
    the library's Sinusoid and of the Python loop."""
    from projctl.control import Target, sine_target

    mech, path, q0, qd0 = paper_setup()

    class MyPath:
        def __call__(self, t):
            return path(t)

        def compiled(self) -> Target:
            return sine_target(path.center, path.amplitude, path.omega, path.phase)

    runs = {}
    for name, traj in (("sinusoid", path), ("own type", MyPath()), ("callable", lambda t: path(t))):
        runs[name] = projctl.simulate(mech, projctl.TrackingController(mech, traj), 0.3, q0=q0, qdot0=qd0)
    runs["python loop"] = projctl.simulate(mech, projctl.TrackingController(mech, lambda t: path(t)), 0.3, q0=q0,
                                           qdot0=qd0, progress=True)
    assert [r.meta["loop"] for r in runs.values()] == ["compiled"] * 3 + ["python"]
    for name, r in runs.items():
        np.testing.assert_allclose(r.tau_a, runs["sinusoid"].tau_a, rtol=1e-10, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(r.x_d, runs["sinusoid"].x_d, rtol=0, atol=1e-15, err_msg=name)


def test_initial_state_is_the_papers_and_consistent(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    phi, A = mech.constraints(q0)
    assert np.linalg.norm(phi) < 1e-12 and np.linalg.norm(A @ qd0) < 1e-12
    # The reconstruction's q(0), q_dot(0) to their 9 printed digits.
    np.testing.assert_allclose(q0, [1.198884019, 2.922305964, 1.380786118, -0.146086011], atol=2e-8)
    np.testing.assert_allclose(qd0, [-5.672889213, -0.103562032, 5.477714656, 0.298736589], atol=2e-7)
    np.testing.assert_allclose(mech.task_value(q0), path(0.0)[0], atol=1e-8)
