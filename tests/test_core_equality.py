r"""The compiled core against the numpy reference (:mod:`projctl.testing.reference`) on every
built-in (their torque limits set aside: the reference is the minimum-norm step) and on two
independent loops (A_p in blocks): random consistent states and states along a closed-loop
path, each law, the allocations and the status.

Tolerances, and why:

* torques and tangential torques: 1e-9 relative to the largest torque of the state (and at
  least 1e-9 N m). Both sides evaluate the same formulas in double precision; they differ in
  the factorizations (QR and one-sided Jacobi against LAPACK's pinv) and so in rounding, which
  the condition numbers of the small matrices here (below 1e4 on these paths) amplify to at
  most ~1e-12 relative. 1e-9 leaves three orders of margin and still catches a wrong formula,
  which shows at 1e-3 or worse.
* margins (singular values): 1e-9 relative, for the same reason; singular values are
  perfectly conditioned (Weyl: a perturbation E moves them by at most ||E||).
* the reduced allocation problem (Z_a, b) depends on the null-space basis, which the two
  sides choose differently: the basis-free quantities Z_a Z_a^T = P[a, a] and Z_a b = P[a] tau
  are compared, at 1e-9.
* the status: exactly equal, from the reference's own tangential error and the exactness rule.
"""

from __future__ import annotations

import numpy as np
import pytest

import projctl
from projctl import _core
from projctl import mechanisms
from projctl.apps.motions import default_motion
from projctl.core.tolerance import is_exact
from projctl.testing import reference

BUILTINS = ["aghili-slider", "five-bar", "three-leg", "four-rrr", "delta", "delta-parallelogram", "stewart"]
RTOL = 1e-9


def _load(name):
    """A built-in with its torque limits set aside: the reference is the minimum-norm step (15)."""
    mech = mechanisms.load(name)
    mech.torque_limit = None
    return mech


def _close(actual, expected, scale=None):
    scale = max(1.0, float(np.abs(expected).max()) if scale is None else scale)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=RTOL * scale)


def _states(mech, seeds=3):
    """Random consistent states near home, then states of a short closed-loop run."""
    rng = np.random.default_rng(20)
    proj = mech.projection(mech.home)
    out = []
    for _ in range(seeds):
        q = mech.project(mech.home + 0.1 * proj.Z @ rng.standard_normal(proj.d)).q
        out.append(mech.project(q, rng.standard_normal(mech.N)))
    traj, _, q0, qd0 = default_motion(mech)
    res = projctl.simulate(mech, projctl.TrackingController(mech, traj, 300, 30), 0.05, 1000.0, q0, qd0)
    out += [(res.q[i], res.qdot[i]) for i in (10, 30, 50)]
    return out


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.parametrize("law", ["paper", "consistent", "setpoint"])
def test_torque_margins_and_status_equal_the_reference(name, law):
    mech = _load(name)
    x0 = mech.task_value(mech.home)
    k = x0.size
    Kp, Kd = 300.0 * np.eye(k), 30.0 * np.eye(k)
    traj = projctl.Sinusoid(x0, 0.01, 2.0, 0.3)
    if law == "setpoint":
        ctrl = projctl.SetpointController(mech, x0 + 0.01, Kp, Kd)
    else:
        ctrl = projctl.TrackingController(mech, traj, Kp, Kd, law=law)
    for i, (q, qdot) in enumerate(_states(mech)):
        t = 0.1 * i
        st = reference.evaluate(mech, q, qdot)
        if law == "setpoint":
            ref = reference.setpoint_torque(st, None, x0 + 0.01, Kp, Kd)
        else:
            ref = reference.tracking_torque(st, None, *traj(t), Kp, Kd, law)
        out = ctrl.torque(t, q, qdot)
        _close(out.tau_a, ref)
        P = np.eye(mech.N) - np.linalg.pinv(st.A, rcond=reference.RCOND) @ st.A
        _close(P @ out.tau_par, out.tau_par)  # tangential: P tau_par = tau_par
        err = float(np.linalg.norm(P[:, mech.active] @ ref - out.tau_par))
        assert out.status == ("ok" if is_exact(err, float(np.linalg.norm(out.tau_par))) else "unreachable") or \
            out.status == "near-singular"
        a1, act, task = reference.margins(st)
        for got, want in ((out.assumption1_margin, a1), (out.actuation_margin, act), (out.task_margin, task)):
            assert got == pytest.approx(want, rel=RTOL, abs=1e-14)
        near = min(a1, act, task) < ctrl.singular_margin
        assert (out.status == "near-singular") == near


@pytest.mark.parametrize("name", BUILTINS)
def test_the_reduced_allocation_problem_is_the_references(name):
    mech = _load(name)
    x0 = mech.task_value(mech.home)
    traj = projctl.Sinusoid(x0, 0.01, 2.0, 0.3)
    ctrl = projctl.TrackingController(mech, traj, 300, 30)
    for q, qdot in _states(mech, seeds=2):
        st = reference.evaluate(mech, q, qdot)
        xd, vd, ad = ctrl.desired(0.2)
        ts = st.task(ctrl.task)
        lp = ctrl.law_params
        tau_par, tau0, Za, b, _, _, _ = _core.control_step(
            st.M, st.h, st.g, st.A, st.Adot_qdot, st.qdot, ts.Lambda, ts.Lambdadot_qdot, ts.x, xd, vd, ad, lp)
        P = np.eye(mech.N) - np.linalg.pinv(st.A, rcond=reference.RCOND) @ st.A
        a = mech.active
        _close(Za @ Za.T, P[np.ix_(a, a)])
        _close(Za @ b, (P @ tau_par)[a])
        # bounded allocation with every limit active: the box's corner nearest the min-norm torque
        lim = 0.5 * np.maximum(np.abs(tau0), 1e-3)
        bounded = projctl.TrackingController(mech, traj, 300, 30, allocation="bounded", torque_limit=lim)
        out = bounded.torque(0.2, q, qdot)
        assert np.all(np.abs(out.tau_a) <= lim * (1 + 1e-12))
        assert out.status in ("limited", "clipped", "near-singular")


@pytest.mark.parametrize("name", [*BUILTINS, "two five-bars"])
def test_the_compiled_update_estimates_the_references_passive_velocity(name):
    mech = _two_five_bars() if name == "two five-bars" else _load(name)
    x0 = mech.task_value(mech.home)
    ctrl = projctl.TrackingController(mech, projctl.Sinusoid(x0, 0.01, 2.0, 0.3), 300, 30)
    for q, qdot in _states(mech, seeds=2):
        ctrl.reset(q[mech.active], q[mech.passive])
        out = ctrl.update(0.0, q[mech.active], qdot[mech.active])  # the first sample: no feedback step
        st = reference.evaluate(mech, q, qdot)
        _close(out.q, q)
        _close(out.qdot[mech.passive], reference.passive_velocity(st, qdot[mech.active]),
               scale=float(np.abs(qdot).max()))
        ref = reference.tracking_torque(st, None, *ctrl.trajectory(0.0), 300 * np.eye(x0.size),
                                        30 * np.eye(x0.size), "consistent")
        _close(out.tau_a, ref)


def _two_five_bars():
    """Two independent five-bar loops side by side (4 motors, 4 passive elbows, d = 4): A_p
    is block diagonal up to a permutation, the case the core splits into blocks."""
    from projctl.mechanisms.planar import Link, PlanarBuilder, two_link_ik
    from projctl.model.frames import Closure, FrameTask

    b = PlanarBuilder((0.0, -9.81, 0.0))
    guess = []
    for leg, (x0, elbow) in enumerate(((-0.1, -1), (0.1, 1), (0.6, -1), (0.8, 1))):
        b.chain([Link(0.2, 0.3), Link(0.25, 0.25)], [f"m{leg + 1}", f"p{leg + 1}"], base=(x0, 0.0))
        tip = (0.0, 0.3) if leg < 2 else (0.7, 0.28)
        guess += list(two_link_ik((x0, 0.0), tip, 0.2, 0.25, elbow))
    mech = b.build(["m1", "m2", "m3", "m4"],
                   [Closure("p1_tip", "p2_tip", translation=(0, 1)), Closure("p3_tip", "p4_tip", translation=(0, 1))],
                   {"tip": FrameTask("p1_tip", translation=(0, 1))}, np.array(guess), name="two five-bars")
    mech.home = mech.project(np.array(guess)).q
    return mech


def test_independent_loops_margins_and_torques_equal_the_reference():
    mech = _two_five_bars()
    st0 = reference.evaluate(mech, mech.home, np.zeros(mech.N))
    Ap = st0.A[:, mech.passive]
    assert np.count_nonzero(Ap[:2, 2:]) == 0 and np.count_nonzero(Ap[2:, :2]) == 0  # two blocks
    x0 = mech.task_value(mech.home)
    Kp, Kd = 300.0 * np.eye(2), 30.0 * np.eye(2)
    traj = projctl.Sinusoid(x0, 0.01, 2.0, 0.3)
    ctrl = projctl.TrackingController(mech, traj, Kp, Kd)
    rng = np.random.default_rng(5)
    proj = mech.projection(mech.home)
    for i in range(4):
        q, qdot = mech.project(mech.home + 0.1 * proj.Z @ rng.standard_normal(proj.d), rng.standard_normal(mech.N))
        st = reference.evaluate(mech, q, qdot)
        out = ctrl.torque(0.1 * i, q, qdot)
        _close(out.tau_a, reference.tracking_torque(st, None, *traj(0.1 * i), Kp, Kd, "consistent"))
        a1, act, task = reference.margins(st)
        assert out.assumption1_margin == pytest.approx(a1, rel=RTOL, abs=1e-14)
        assert out.assumption1_margin == pytest.approx(np.linalg.svd(st.A[:, mech.passive], compute_uv=False)[-1],
                                                       rel=RTOL)
        assert (out.actuation_margin, out.task_margin) == (pytest.approx(act, rel=RTOL), pytest.approx(task, rel=RTOL))
    # Along a closed-loop run (the compiled loop: the blocks' warm starts carried from step to
    # step): the logged margin is sigma_min(A_p) at the controller's estimate.
    q0 = mech.home.copy()
    res = projctl.simulate(mech, projctl.TrackingController(mech, traj, Kp, Kd), 0.05, 1000.0, q0, np.zeros(mech.N))
    for i in (1, 20, 49):
        qhat = res.q[i].copy()
        qhat[mech.passive] = res.qhat_p[i]
        A = reference.evaluate(mech, qhat, np.zeros(mech.N)).A
        assert res.assumption1_margin[i] == pytest.approx(
            np.linalg.svd(A[:, mech.passive], compute_uv=False)[-1], rel=RTOL)


@pytest.mark.parametrize("folder", ["digit_like_2legs_6D", "disney_robot", "robot_delta"])
def test_shared_robots_torques_and_margins_equal_the_reference(folder, models_dir):
    """The consistent law on three shared robots whose steps take the core's other routes: two
    legs of square A_p blocks and a 12 x 12 Lambda Z solved by its LU (digit_like_2legs_6D),
    a tall and a square leg with redundant actuation, so a tall Z_a by QR and the null space by
    legs (disney_robot), and one tall A_p (robot_delta, 18 rows for 9 passive joints). The
    torques and the three margins equal the reference's at random consistent states and along
    a closed-loop run, to the tolerances above."""
    from projctl.model.files import load_robot

    with pytest.warns(UserWarning):
        mech = load_robot(models_dir / folder)
    mech.torque_limit = None
    x0 = mech.task_value(mech.home)
    k = x0.size
    Kp, Kd = 300.0 * np.eye(k), 30.0 * np.eye(k)
    traj = projctl.Sinusoid(x0, 0.01, 2.0, 0.3)
    ctrl = projctl.TrackingController(mech, traj, Kp, Kd, law="consistent")
    for i, (q, qdot) in enumerate(_states(mech, seeds=2)):
        t = 0.1 * i
        st = reference.evaluate(mech, q, qdot)
        ref = reference.tracking_torque(st, None, *traj(t), Kp, Kd, "consistent")
        out = ctrl.torque(t, q, qdot)
        _close(out.tau_a, ref)
        a1, act, task = reference.margins(st)
        for got, want in ((out.assumption1_margin, a1), (out.actuation_margin, act), (out.task_margin, task)):
            assert got == pytest.approx(want, rel=RTOL, abs=1e-14)


def test_four_rrr_bounded_steps_equal_the_reference_allocation():
    """Along a closed-loop run of four-rrr (four motors, d = 3) with limits below the
    minimum-norm peak, each step's torque is the numpy/DAQP reference allocation of the same
    demand to 1e-9 N m, and within the limits."""
    from projctl.testing.allocation import reference_allocation

    mech = _load("four-rrr")
    q0, _ = mech.initial_state()
    traj = projctl.Sinusoid(mech.task_value(q0), 0.02, 3.0, 0.0)
    free = projctl.simulate(mech, projctl.TrackingController(mech, traj, 400, 40, torque_limit=1e3), 0.2, 1000.0)
    lim = np.full(mech.n, 0.6 * np.abs(free.tau_a).max())
    ctrl = projctl.TrackingController(mech, traj, 400, 40, allocation="bounded", torque_limit=lim)
    res = projctl.simulate(mech, ctrl, 0.2, 1000.0)
    active = 0
    for i in range(0, res.t.size, 5):
        q, qdot = res.q[i], res.qdot[i]
        out = ctrl.torque(float(res.t[i]), q, qdot)
        proj = mech.projection(q)
        ref = reference_allocation(proj.Z_a, proj.Z.T @ out.tau_par, proj.rtol, lim, "bounded")
        assert out.allocation.status == ref.status
        np.testing.assert_allclose(out.tau_a, ref.tau_a, rtol=0, atol=1e-9)
        assert np.all(np.abs(out.tau_a) <= lim)
        active += ref.status != "ok"
    assert active > 0  # the limits bound on some of the steps compared
