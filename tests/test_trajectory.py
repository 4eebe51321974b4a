"""Trajectories (projctl.control.trajectory): waypoints through quintic segments and sampled
trajectories, checked by finite differences and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import projctl
from projctl import InputError
from projctl.apps.cli import main
from projctl.control.trajectory import MinimumJerk, SampledTrajectory, Waypoints, trajectory_from_spec

H = 1e-6


def _fd(traj, t):
    """Central differences of x and x_dot at t."""
    (xm, vm, _), (xp, vp, _) = traj(t - H), traj(t + H)
    return (xp - xm) / (2 * H), (vp - vm) / (2 * H)


def test_waypoints_pass_through_the_points_with_continuous_derivatives():
    points = [[0.0, 0.0], [0.1, 0.05], [0.2, 0.0], [0.2, 0.1]]
    w = Waypoints(points, [1.0, 0.5, 2.0], start=0.2)
    knots = 0.2 + np.array([0.0, 1.0, 1.5, 3.5])
    for knot, p in zip(knots, points):
        np.testing.assert_allclose(w(knot)[0], p, atol=1e-12)
    # At rest at both ends.
    for t in (knots[0], knots[-1]):
        np.testing.assert_allclose(w(t)[1], 0, atol=1e-12)
        np.testing.assert_allclose(w(t)[2], 0, atol=1e-12)
    # Continuity of x, x_dot, x_ddot across every interior knot.
    for knot in knots[1:-1]:
        for a, b in zip(w(knot - 1e-9), w(knot + 1e-9)):
            np.testing.assert_allclose(a, b, atol=1e-6)
    # x_dot and x_ddot are the derivatives of x (finite differences inside the segments).
    for t in np.linspace(0.25, 3.65, 13):
        dx, dv = _fd(w, t)
        _, v, a = w(t)
        np.testing.assert_allclose(dx, v, atol=1e-6)
        np.testing.assert_allclose(dv, a, atol=1e-5)
    assert w.duration == pytest.approx(3.5)


def test_a_single_segment_is_the_minimum_jerk_move():
    w = Waypoints([[0.0], [1.0]], [2.0])
    mj = projctl.MinimumJerk([0.0], [1.0], 2.0)
    for t in np.linspace(0, 2, 9):
        for a, b in zip(w(t), mj(t)):
            np.testing.assert_allclose(a, b, atol=1e-12)


def test_sampled_trajectory_interpolates_a_smooth_motion(tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    x = np.column_stack([np.sin(2 * t), np.cos(t)])
    path = tmp_path / "samples.csv"
    path.write_text("t,x,y\n" + "\n".join(f"{a},{b},{c}" for a, b, c in zip(t, *x.T)))
    traj = SampledTrajectory.from_csv(path)
    for s in (0.3, 1.0, 1.7):
        xs, vs, as_ = traj(s)
        np.testing.assert_allclose(xs, [np.sin(2 * s), np.cos(s)], atol=1e-7)
        np.testing.assert_allclose(vs, [2 * np.cos(2 * s), -np.sin(s)], atol=1e-5)
        np.testing.assert_allclose(as_, [-4 * np.sin(2 * s), -np.cos(s)], atol=1e-3)
    np.testing.assert_allclose(traj(5.0)[0], x[-1])  # held after the last sample
    np.testing.assert_allclose(traj(5.0)[1], 0.0)


@pytest.mark.parametrize("make, match", [
    (lambda: Waypoints([[0.0, 0.0]], []), "two finite waypoints"),
    (lambda: Waypoints([[0.0], [1.0]], [-1.0]), "durations must be positive"),
    (lambda: Waypoints([[0.0], [1.0]], [1.0, 2.0]), "durations must have length 1"),
    (lambda: SampledTrajectory([0, 1, 1, 2], [0, 1, 2, 3]), "strictly increasing"),
    (lambda: SampledTrajectory([0, 1], [0, 1]), "at least 4"),
    (lambda: trajectory_from_spec({"waypoints": [[0], [1]]}), "durations"),
    (lambda: trajectory_from_spec(5), "CSV path or a mapping"),
    (lambda: trajectory_from_spec("/no/such.csv"), "No such file"),
])
def test_bad_trajectories_are_refused(make, match):
    with pytest.raises(InputError, match=match):
        make()


def test_cli_simulate_with_a_trajectory_file(tmp_path, capsys):
    mech = projctl.mechanisms.load("five-bar")
    x0 = mech.task_value(mech.home)
    spec = tmp_path / "path.yaml"
    spec.write_text(f"waypoints: [[{x0[0]}, {x0[1]}], [{x0[0] + 0.02}, {x0[1]}], [{x0[0] + 0.02}, {x0[1] + 0.01}]]\n"
                    "durations: [0.2, 0.2]\n")
    out = tmp_path / "run"
    assert main(["simulate", "five-bar", "--trajectory", str(spec), "--duration", "0.5", "--out", str(out),
                 "--quiet"]) == 0
    log = projctl.Results.load_npz(out / "log.npz")
    np.testing.assert_allclose(log["x_d"][-1], [x0[0] + 0.02, x0[1] + 0.01], atol=1e-12)
    assert np.abs(log["x"] - log["x_d"]).max() < 1e-3  # tracked
    capsys.readouterr()
    assert main(["simulate", "five-bar", "--trajectory", str(tmp_path / "none.csv"), "--quiet"]) == 2


def test_vectorised_samples_equal_the_pointwise_values():
    """``sample`` (one vectorised call, used before a compiled run) against ``__call__`` at
    every time, inside, at and beyond the ends."""
    import numpy as np

    from projctl.control.trajectory import MinimumJerk, SampledTrajectory, Waypoints, sample_on_grid

    t = np.linspace(-0.5, 4.0, 451)
    trajs = [MinimumJerk([0.0, 1.0], [0.5, -1.0], 2.0),
             Waypoints([[0.0, 0.0], [0.1, 0.2], [0.3, -0.1], [0.2, 0.0]], [1.0, 0.5, 1.5], start=0.2),
             SampledTrajectory(np.linspace(0, 3, 13), np.c_[np.sin(np.linspace(0, 3, 13)), np.linspace(0, 1, 13)])]
    for traj in trajs:
        table = sample_on_grid(traj, t, 2)
        expected = np.array([np.concatenate(traj(float(ti))) for ti in t])
        np.testing.assert_allclose(table, expected, rtol=1e-12, atol=1e-12)
        plain = sample_on_grid(lambda ti, traj=traj: traj(ti), t, 2)  # no sample method: one call per time
        np.testing.assert_array_equal(plain, expected)


def test_a_trajectory_sampled_for_a_run_is_checked():
    import numpy as np
    import pytest

    from projctl.control.trajectory import sample_on_grid
    from projctl.errors import InputError

    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(InputError, match="not finite at t = 0.5"):
        sample_on_grid(lambda s: (np.array([np.nan if s == 0.5 else 0.0]), np.zeros(1), np.zeros(1)), t, 1)
    with pytest.raises(InputError, match="size 2"):
        sample_on_grid(lambda s: (np.zeros(3), np.zeros(3), np.zeros(3)), t, 2)


def test_a_plain_function_is_sampled_in_one_call_where_it_vectorises():
    """A numpy-written function of t (per-component vectors) is called on the whole grid once
    (plus its five checks) and gives its pointwise values; a scalar-only function and one
    whose array call computes something else fall back to one call per time, with the same
    result as calling it at each time."""
    import math

    import numpy as np

    from projctl.control.trajectory import sample_on_grid

    t = np.arange(400) / 1000.0
    c, a, w = np.array([0.1, -0.2]), np.array([0.03, 0.05]), np.array([2.0, 3.0])
    calls = {"n": 0}

    def numpy_function(s):
        calls["n"] += 1
        return c + a * np.sin(w * s), a * w * np.cos(w * s), -a * w * w * np.sin(w * s)

    def scalar_function(s):
        return (np.array([0.1 + 0.03 * math.sin(2.0 * s), 0.0]), np.zeros(2), np.zeros(2))

    def wrong_on_arrays(s):  # on an array: the mean time, a different function
        m = float(np.mean(s))
        return np.array([m, 2 * m]), np.zeros(2), np.zeros(2)

    expected = {f: np.array([np.concatenate([np.asarray(p, float) for p in f(float(ti))]) for ti in t])
                for f in (numpy_function, scalar_function, wrong_on_arrays)}
    calls["n"] = 0
    np.testing.assert_allclose(sample_on_grid(numpy_function, t, 2), expected[numpy_function], rtol=1e-12,
                               atol=1e-14)
    assert calls["n"] <= 6  # one call on the grid and five checks, not 400
    for f in (scalar_function, wrong_on_arrays):
        np.testing.assert_array_equal(sample_on_grid(f, t, 2), expected[f])


@pytest.mark.parametrize("make", [
    lambda: Waypoints([[0.0, 0.0], [1.0, 2.0], [0.5, -1.0], [2.0, 2.0]], [0.3, 0.5, 0.2], start=0.1),
    lambda: MinimumJerk([0.0, 1.0], [1.0, -1.0], 0.7),
    lambda: SampledTrajectory(np.linspace(0.0, 1.0, 9), np.c_[np.sin(3 * np.linspace(0.0, 1.0, 9)),
                                                            np.linspace(0.0, 1.0, 9) ** 2]),
], ids=["waypoints", "minimum-jerk", "sampled"])
def test_the_compiled_piecewise_target_equals_the_python_trajectory(make):
    """The C++ evaluation of a trajectory's compiled polynomial segments (Horner, with both
    derivatives) against the trajectory's own numpy values, inside, at the knots and on the
    held ends."""
    from projctl import _core

    traj = make()
    tg = traj.compiled()
    # the trajectory's own numpy formula (Waypoints' __call__ is the compiled target itself)
    reference = traj.reference if hasattr(traj, "reference") else traj
    span = (tg.p0[0], tg.p0[-1])
    times = np.concatenate([np.linspace(span[0] - 0.2, span[1] + 0.3, 301), tg.p0])
    for t in times:
        got = tg(float(t))
        for g, r in zip(got, reference(float(t))):
            np.testing.assert_allclose(g, r, rtol=1e-11, atol=1e-9)
