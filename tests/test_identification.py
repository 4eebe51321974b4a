"""Calibration and identification of closed chains, each checked against an independent result:
Pinocchio's RNEA through the KKT form of the closure, noise-free simulated data from a known
plant, hand-derived unidentifiable parameters, and the physical-consistency conditions."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import projctl
from projctl.errors import IdentificationError, InputError
from projctl.identification.data import ExperimentLog, PoseData, read_log, read_poses, write_log, write_poses
from projctl.identification.dynamic import identify_dynamics
from projctl.identification.geometry import bake, calibration_model
from projctl.identification.kinematic import calibrate, measured_task
from projctl.identification.regressor import ChainRegressor, base_parameters, random_states, standard_parameters
from projctl.identification.robotfile import write_robot
from projctl.model.drives import MotorFriction

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "identification"


def _selection(mech) -> np.ndarray:
    n = mech.n
    S = np.zeros((n, mech.N))
    S[np.arange(n), mech.active] = 1.0
    return S


def _kkt_motor_torque(mech, q, qd, qdd, pi=None) -> np.ndarray:
    """A motor torque that produces the motion, from the KKT form of the closure: the least-
    squares solution of [S^T A^T] [tau; lambda] = RNEA(q, qd, qdd) (exact for a consistent state)."""
    model = mech.model
    tau_tree = pin.rnea(model, model.createData(), q, qd, qdd)
    _, A = mech.constraints(q)
    KKT = np.hstack([_selection(mech).T, A.T])
    sol = np.linalg.lstsq(KKT, tau_tree, rcond=None)[0]
    assert np.linalg.norm(KKT @ sol - tau_tree) <= 1e-9 * max(1.0, float(np.linalg.norm(tau_tree)))
    return sol[: mech.n]


def _exact_log(true, duration=4.0, dt=2e-3, amplitude=0.15, seed=0):
    """Noise-free data of ``true`` along a smooth motion of d independent motors, with exact
    velocities and accelerations, and the motor torques of the KKT form (friction added)."""
    proj = true.projection(true.home)
    coords = list(true.active[: proj.d])
    free = [i for i in range(true.N) if i not in coords]
    rng = np.random.default_rng(seed)
    A = rng.uniform(-amplitude, amplitude, (proj.d, 3))
    w = 2 * np.pi * 0.4 * np.arange(1, 4)
    q = true.home.copy()
    t = np.arange(0.0, duration, dt)
    QA, QD, QDD, TAU = [], [], [], []
    for tt in t:
        x, v, a = (A * np.sin(w * tt)).sum(1), (A * w * np.cos(w * tt)).sum(1), (-A * w * w * np.sin(w * tt)).sum(1)
        for _ in range(50):
            q[coords] = true.home[coords] + x
            phi, J = true.constraints(q)
            q[free] -= np.linalg.lstsq(J[:, free], phi, rcond=None)[0]
            if np.linalg.norm(true.phi(q)) < 1e-14:
                break
        Z = true.evaluate(q, np.zeros(true.N), tasks=False).projection.Z
        qd = Z @ np.linalg.solve(Z[coords], v)
        st = true.evaluate(q, qd, tasks=False)
        c = -np.linalg.pinv(st.A) @ st.Adot_qdot
        qdd = Z @ np.linalg.solve(Z[coords], a - c[coords]) + c
        tau = _kkt_motor_torque(true, q, qd, qdd)
        if true.friction is not None:
            tau = tau + true.friction.torque(qd[true.active])
        QA.append(q[true.active].copy())
        QD.append(qd[true.active])
        QDD.append(qdd[true.active])
        TAU.append(tau)
    return ExperimentLog(t, np.array(QA), np.array(TAU), np.array(QD), np.array(QDD), source="exact")


def _true_plant(name: str, seed: int = 3):
    nominal = projctl.mechanisms.load(name)
    true = nominal.perturbed(0.2, seed=seed, com=0.005)
    true.friction = MotorFriction.checked(np.linspace(0.03, 0.06, nominal.n), np.linspace(0.05, 0.1, nominal.n),
                                          nominal.n)
    return nominal, true


# ------------------------------------------------------------------ the regressor


@pytest.mark.parametrize("name", ["aghili-slider", "five-bar", "delta"])
def test_the_regressor_times_the_parameters_is_rnea_through_the_closure(name):
    mech = projctl.mechanisms.load(name)
    reg = ChainRegressor(mech)
    pi = standard_parameters(mech)
    for q, qd, qdd in random_states(mech, 5, seed=1):
        Y, Pi = reg.at(q, qd, qdd)
        tau = _kkt_motor_torque(mech, q, qd, qdd)
        np.testing.assert_allclose(Y @ pi, Pi @ tau, atol=1e-9 * max(1.0, float(np.abs(tau).max())))
        np.testing.assert_allclose(Pi @ Pi, Pi, atol=1e-12)  # a projector


def test_a_body_that_only_translates_has_unidentifiable_first_moments_and_inertia():
    # The slider's link 4 keeps its orientation (q1 + q2 + q3 + q4 = theta_s): for a translating
    # body, m c and I do no work on any consistent motion; only its mass acts.
    mech = projctl.mechanisms.load("aghili-slider")
    base = base_parameters(mech)
    never = base.unidentifiable()
    for p in ("q4.mx", "q4.my", "q4.mz", "q4.Ixx", "q4.Izz"):
        assert p in never
    assert "q4.m" not in never
    # and a planar mechanism's out-of-plane inertias never act either
    assert "q1.Ixx" in never and "q2.Iyy" in never


def test_base_parameters_reproduce_the_regressor():
    mech = projctl.mechanisms.load("five-bar")
    base = base_parameters(mech)
    reg = ChainRegressor(mech)
    pi = np.random.default_rng(0).normal(size=base.K.shape[1])
    for q, qd, qdd in random_states(mech, 4, seed=5):
        Y, _ = reg.at(q, qd, qdd)
        np.testing.assert_allclose(Y[:, base.independent] @ base.of(pi), Y @ pi, atol=1e-10 * np.abs(Y @ pi).max())


# ------------------------------------------------------------------ dynamics


@pytest.mark.parametrize("name", ["aghili-slider", "five-bar"])
def test_noise_free_data_recover_the_base_parameters_and_the_friction(name):
    nominal, true = _true_plant(name)
    log = _exact_log(true)
    res = identify_dynamics(nominal, log)
    truth = np.concatenate([res.base.of(standard_parameters(true)), true.friction.viscous, true.friction.coulomb])
    scale = np.maximum(np.abs(truth), 1e-3 * np.abs(truth).max())
    assert np.max(np.abs(res.value - truth) / scale) < 1e-8  # least squares
    assert np.max(np.abs(res.consistent - truth) / scale) < 1e-5  # the consistent fit, its prior's pull aside
    np.testing.assert_allclose(res.friction.viscous, true.friction.viscous, rtol=1e-5)
    np.testing.assert_allclose(res.friction.coulomb, true.friction.coulomb, rtol=1e-5)


def test_a_log_of_currents_recovers_the_torque_constants_relative_to_the_first():
    nominal, true = _true_plant("five-bar")
    nominal.torque_constant = np.array([0.5, 0.5])
    k_true = np.array([0.5, 0.62])  # [N m/A]; the first motor's is the nominal one
    clean = _exact_log(true)
    log = ExperimentLog(clean.t, clean.q_a, clean.tau_a / k_true, clean.qdot_a, clean.qddot_a, source="currents",
                        currents=True)
    res = identify_dynamics(nominal, log)
    np.testing.assert_allclose(res.mechanism.torque_constant, k_true, rtol=1e-8)
    truth = res.base.of(standard_parameters(true))
    np.testing.assert_allclose(res.value[: truth.size], truth, rtol=1e-7, atol=1e-9 * np.abs(truth).max())


def _physically_consistent(pi: np.ndarray) -> bool:
    for k in range(0, pi.size, 10):
        p = pi[k : k + 10]
        if p[0] == 0.0 and not np.any(p):
            continue
        J = pin.PseudoInertia.FromDynamicParameters(p).toMatrix()
        if p[0] <= 0 or np.linalg.eigvalsh(0.5 * (J + J.T)).min() <= 0:
            return False
        I = pin.Inertia.FromDynamicParameters(p).inertia  # about the centre of mass
        e = np.linalg.eigvalsh(I)
        if not (e[0] + e[1] >= e[2] - 1e-12 and e.min() > 0):  # the triangle inequality
            return False
    return True


def test_noisy_data_give_consistent_parameters_with_the_truth_within_three_sigma():
    nominal, true = _true_plant("five-bar")
    clean = _exact_log(true)
    inside = []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        noisy = ExperimentLog(clean.t, clean.q_a, clean.tau_a + rng.normal(0.0, 0.01, clean.tau_a.shape),
                              clean.qdot_a, clean.qddot_a, source="noisy")
        res = identify_dynamics(nominal, noisy)
        assert _physically_consistent(res.standard)
        truth = np.concatenate([res.base.of(standard_parameters(true)), true.friction.viscous, true.friction.coulomb])
        inside.append(np.mean(np.abs(res.value - truth) <= 3.0 * res.sigma))
    assert np.mean(inside) >= 0.9  # 3 sigma holds 99.7 %; most parameters of most draws


def test_consistency_is_enforced_on_data_that_ask_for_a_negative_mass():
    nominal, true = _true_plant("five-bar")
    clean = _exact_log(true)
    # torques that a plant with a heavier-than-possible negative payload would need: flip a part
    bad = ExperimentLog(clean.t, clean.q_a, -0.5 * clean.tau_a, clean.qdot_a, clean.qddot_a, source="bad")
    res = identify_dynamics(nominal, bad)
    assert _physically_consistent(res.standard)
    assert np.all(res.friction.viscous >= 0) and np.all(res.friction.coulomb >= 0)


def test_a_poor_excitation_is_refused_naming_the_parameters():
    mech = projctl.mechanisms.load("five-bar")
    T = 400
    q = np.tile(mech.home[mech.active], (T, 1))  # the robot never moves
    log = ExperimentLog(np.arange(T) * 1e-3, q, np.zeros((T, mech.n)), np.zeros((T, mech.n)),
                        np.zeros((T, mech.n)), source="still")
    with pytest.raises(IdentificationError, match=r"does not move the parameters .*b m1"):
        identify_dynamics(mech, log)


@pytest.mark.parametrize("change, match", [
    (lambda lg: ExperimentLog(lg.t, lg.q_a[:, :1], lg.tau_a), "q_a must be"),
    (lambda lg: ExperimentLog(lg.t, lg.q_a, np.where(np.arange(lg.t.size)[:, None] == 7, np.nan, lg.tau_a)),
     "NaN or inf"),
    (lambda lg: ExperimentLog(lg.t[::-1].copy(), lg.q_a, lg.tau_a), "increase strictly"),
    (lambda lg: ExperimentLog(lg.t[:10], lg.q_a[:10], lg.tau_a[:10]), "too few"),
])
def test_bad_logs_are_refused_naming_the_argument(change, match):
    mech = projctl.mechanisms.load("five-bar")
    T = 500
    t = np.arange(T) * 1e-3
    good = ExperimentLog(t, np.tile(mech.home[mech.active], (T, 1)), np.zeros((T, mech.n)))
    with pytest.raises(InputError, match=match):
        identify_dynamics(mech, change(good))


# ------------------------------------------------------------------ kinematics


def _poses(true, frame, translation, K=30, offsets=None, seed=1, spread=0.3):
    rng = np.random.default_rng(seed)
    data = true.model.createData()
    readings, values = [], []
    while len(readings) < K:
        proj = true.projection(true.home)
        q = true.project(true.home + proj.Z @ rng.uniform(-spread, spread, proj.d)).q
        if true.projection(q).assumption1_margin < 0.05:
            continue
        pin.framesForwardKinematics(true.model, data, q)
        values.append(data.oMf[true.model.getFrameId(frame)].translation[list(translation)])
        readings.append(q[true.active] + (0.0 if offsets is None else offsets))
    return PoseData(np.array(readings), np.array(values), frame, translation, ())


@pytest.mark.parametrize("name, frame, translation", [("aghili-slider", "A", (0, 1)), ("five-bar", "p1_tip", (0, 1)),
                                                      ("delta", None, (0, 1, 2))])
def test_noise_free_poses_recover_the_identifiable_geometry(name, frame, translation):
    mech = projctl.mechanisms.load(name)
    frame = frame or next(iter(mech.tasks.values())).frame_a
    # which parameters the poses determine, at the nominal model
    probe = calibrate(mech, _poses(mech, frame, translation, seed=2))
    cal = calibration_model(mech, measured_task(mech, frame, translation, ()))
    rng = np.random.default_rng(4)
    truth = np.zeros(probe.value.size)
    truth[probe.identified] = rng.normal(0.0, 1e-3, probe.identified.sum())
    true = bake(mech, cal, truth[: -mech.n])
    res = calibrate(mech, _poses(true, frame, translation, offsets=truth[-mech.n :]), prior=None)
    assert res.converged
    np.testing.assert_allclose(res.value[res.identified], truth[res.identified], rtol=0, atol=1e-9)
    assert res.rms_after < 1e-10


def test_a_planar_measurement_leaves_the_out_of_plane_geometry_unidentified():
    mech = projctl.mechanisms.load("aghili-slider")
    res = calibrate(mech, _poses(mech, "A", (0, 1)))
    names = dict(zip(res.names, res.identified))
    # a shift along z or a tilt of a joint placement moves no planar point in the plane to first order
    for p in ("joint q1: z", "joint q2: z", "joint q1: rx", "joint q2: ry"):
        assert not names[p]
    assert names["joint q1: x"] and names["joint q2: x"] and names["offset q1"]
    assert any("joint q1: z" in dict(combo) for combo in res.unidentifiable)
    assert np.all(np.isnan(res.sigma[~res.identified])) and np.all(res.sigma[res.identified] > 0)


@pytest.mark.parametrize("change, match", [
    (lambda p: PoseData(p.readings, p.values, "no-such-frame", p.translation), "not a frame"),
    (lambda p: PoseData(p.readings[:, :1], p.values, p.frame, p.translation), "encoder readings must be"),
    (lambda p: PoseData(p.readings, p.values[:, :1], p.frame, p.translation), "measurements must be"),
    (lambda p: PoseData(p.readings, p.values * np.nan, p.frame, p.translation), "NaN"),
])
def test_bad_poses_are_refused_naming_the_argument(change, match):
    mech = projctl.mechanisms.load("five-bar")
    good = _poses(mech, "p1_tip", (0, 1), K=5)
    with pytest.raises(InputError, match=match):
        calibrate(mech, change(good))


def test_the_prior_keeps_what_the_poses_barely_see_near_nominal():
    # With poses only near home, the joint placements are poorly determined: with the CAD
    # tolerances as a prior, their estimates stay within a few tolerances; without, not.
    mech = projctl.mechanisms.load("five-bar")
    rng = np.random.default_rng(3)
    poses = _poses(mech, "p1_tip", (0, 1), K=8, spread=0.02)
    noisy = PoseData(poses.readings, poses.values + rng.normal(0.0, 5e-5, poses.values.shape), poses.frame,
                     poses.translation, noise=5e-5)
    free = calibrate(mech, noisy, prior=None)
    held = calibrate(mech, noisy)
    geometry = np.array([not nm.startswith("offset") for nm in held.names]) & held.identified
    assert np.abs(held.value[geometry]).max() < 5e-3
    assert np.abs(free.value[geometry]).max() > np.abs(held.value[geometry]).max()
    assert np.all(held.sigma[held.identified] <= free.sigma[held.identified] + 1e-15)  # the prior's information


def test_redundant_readings_calibrate_what_only_the_loops_see():
    # The slider's third motor: no tracker sees its offset, but the loops make its reading agree
    # with the other two.
    mech = projctl.mechanisms.load("aghili-slider")
    offsets = np.array([0.0, 0.0, 0.004])
    poses = _poses(mech, "A", (0, 1), offsets=offsets)
    extra = _poses(mech, "A", (0, 1), K=100, offsets=offsets, seed=9).readings
    res = calibrate(mech, poses, readings=extra, prior=None)
    assert res.offsets[2] == pytest.approx(0.004, abs=1e-9)


# ------------------------------------------------------------------ files and controllers


@pytest.mark.parametrize("name", ["aghili-slider", "five-bar", "stewart"])
def test_a_written_robot_folder_loads_as_the_same_model(name, tmp_path):
    mech = projctl.mechanisms.load(name)
    mech.friction = MotorFriction.checked(0.1, 0.2, mech.n)
    mech.encoder_offset = np.linspace(-0.01, 0.01, mech.n)
    other = projctl.load_robot(write_robot(mech, tmp_path / "robot"))
    assert other.coordinate_names == mech.coordinate_names and other.active_names == mech.active_names
    np.testing.assert_allclose(other.friction.viscous, mech.friction.viscous)
    np.testing.assert_allclose(other.encoder_offset, mech.encoder_offset)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v = mech.home + 0.1 * rng.standard_normal(mech.N), rng.standard_normal(mech.N)
        a, b = mech.evaluate(q, v), other.evaluate(q, v)
        np.testing.assert_allclose(b.M, a.M, atol=1e-9 * np.abs(a.M).max())
        np.testing.assert_allclose(b.h, a.h, atol=1e-9 * max(1.0, np.abs(a.h).max()))
        np.testing.assert_allclose(b.phi, a.phi, atol=1e-12)
        np.testing.assert_allclose(b.A, a.A, atol=1e-12)
        for task in mech.tasks:
            np.testing.assert_allclose(b.tasks[task].x, a.tasks[task].x, atol=1e-12)


def test_the_controller_removes_the_offsets_and_compensates_the_friction():
    from projctl.apps.experiments.paper import desired_path

    mech = projctl.mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    plain = projctl.TrackingController(mech, desired_path())
    expected = plain.update(0.0, q0[mech.active], qd0[mech.active]).tau_a
    calibrated = projctl.mechanisms.load("aghili-slider")
    calibrated.encoder_offset = np.array([0.01, -0.02, 0.005])
    calibrated.friction = MotorFriction.checked([0.1, 0.2, 0.3], [0.05, 0.0, 0.1], 3)
    ctrl = projctl.TrackingController(calibrated, desired_path())
    out = ctrl.update(0.0, q0[mech.active] + calibrated.encoder_offset, qd0[mech.active])
    v = qd0[mech.active]
    friction = np.array([0.1, 0.2, 0.3]) * v + np.array([0.05, 0.0, 0.1]) * np.tanh(v / 1e-2)  # the law, by hand
    np.testing.assert_allclose(out.tau_a, expected + friction, atol=1e-9)
    # within a declared limit the compensation is clipped, and the step says so
    ctrl.torque_limit = np.abs(expected).max() + 0.01
    ctrl.allocation = "bounded"
    ctrl.reset(q0[mech.active], q0[mech.passive])
    out = ctrl.update(0.0, q0[mech.active] + calibrated.encoder_offset, qd0[mech.active])
    assert np.all(np.abs(out.tau_a) <= ctrl.torque_limit + 1e-12) and out.status == "clipped"


def test_the_robot_file_keys_of_the_drives_are_checked(tmp_path):
    mech = projctl.mechanisms.load("five-bar")
    folder = write_robot(mech, tmp_path / "robot")
    text = (folder / "robot.yaml").read_text()
    (folder / "robot.yaml").write_text(text + "friction: {viscous: [-1, 0]}\n")
    with pytest.raises(projctl.ModelError, match="friction"):
        projctl.load_robot(folder)
    (folder / "robot.yaml").write_text(text + "encoder_offset: [0.1]\n")
    with pytest.raises(projctl.ModelError, match="encoder_offset"):
        projctl.load_robot(folder)


# ------------------------------------------------------------------ files of data


def test_logs_and_poses_round_trip_through_their_files(tmp_path):
    mech = projctl.mechanisms.load("five-bar")
    T = 100
    rng = np.random.default_rng(0)
    log = ExperimentLog(np.arange(T) * 1e-3, rng.normal(size=(T, 2)), rng.normal(size=(T, 2)))
    for suffix in (".csv", ".npz"):
        back = read_log(write_log(tmp_path / f"log{suffix}", log, mech), mech)
        np.testing.assert_allclose(back.q_a, log.q_a, rtol=1e-9)
        np.testing.assert_allclose(back.tau_a, log.tau_a, rtol=1e-9)
    poses = PoseData(rng.normal(size=(6, 2)), rng.normal(size=(6, 2)), "p1_tip", (0, 1), (), noise=1e-4)
    for suffix in (".csv", ".npz"):
        back = read_poses(write_poses(tmp_path / f"p{suffix}", poses, mech), mech, frame="p1_tip",
                          noise=1e-4 if suffix == ".csv" else None)
        np.testing.assert_allclose(back.values, poses.values, rtol=1e-9)
        assert back.translation == (0, 1) and back.noise == 1e-4


def test_a_binary_file_is_refused_in_one_line(tmp_path):
    mech = projctl.mechanisms.load("five-bar")
    bad = tmp_path / "log.csv"
    bad.write_bytes(b"\x89PNG\x00\xff\xfe")
    with pytest.raises(InputError, match="cannot be read"):
        read_log(bad, mech)


# ------------------------------------------------------------------ the workflow


def test_the_example_files_identify_from_the_command_line(tmp_path):
    if not (EXAMPLES / "log.csv").is_file():
        pytest.skip(f"the example files {EXAMPLES} are absent")
    done = subprocess.run([sys.executable, "-m", "projctl.apps.cli", "identify", "five-bar", "--data",
                           str(EXAMPLES / "log.csv"), "--poses", str(EXAMPLES / "poses.csv"), "--encoder-noise",
                           "4.4e-4", "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "calibration:" in done.stdout and "dynamics:" in done.stdout
    robot = projctl.load_robot(tmp_path / "robot")
    assert robot.friction is not None and robot.encoder_offset is not None
    for f in ("report.json", "report.md", "torques.png"):
        assert (tmp_path / f).is_file()


def test_the_command_line_names_a_bad_log_in_one_line(tmp_path):
    bad = tmp_path / "log.csv"
    bad.write_text("t,q_m1,q_m2,tau_m1,tau_m2\n0,1,2,3,4\n")
    done = subprocess.run([sys.executable, "-m", "projctl.apps.cli", "identify", "five-bar", "--data", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "too few" in done.stderr


def test_the_excitation_keeps_to_its_limits_and_starts_and_ends_at_rest(tmp_path):
    from projctl.control.trajectory import SampledTrajectory
    from projctl.identification.excitation import design_excitation

    mech = projctl.mechanisms.load("five-bar")
    mech.torque_limit = np.array([1.3, 1.3])  # (gravity alone takes about 1 N m at home)
    exc = design_excitation(mech, duration=6.0, candidates=3, refine=0, samples=40)
    x0, v0, _ = exc(0.0)
    x1, v1, _ = exc(6.0)
    np.testing.assert_allclose(x0, mech.home[list(exc.coordinates)], atol=1e-12)
    np.testing.assert_allclose(x1, mech.home[list(exc.coordinates)], atol=1e-12)
    assert np.abs(v0).max() < 1e-12 and np.abs(v1).max() < 1e-12
    # the torques of the nominal model, recomputed from the KKT form at the checked instants
    reg = ChainRegressor(mech)
    home = mech.projection(mech.home)
    margin = 0.5 * min(home.assumption1_margin, np.linalg.svd(home.Z[list(exc.coordinates)], compute_uv=False)[-1])
    for t in np.linspace(exc.ramp, 6.0 - exc.ramp, 40):
        cr, m = reg.rows_at(exc.coordinates, *exc(t))
        assert np.abs(_kkt_motor_torque(mech, cr.q, cr.qdot, cr.qdd)).max() <= 1.3 + 1e-9
        assert m >= margin - 1e-12
    back = SampledTrajectory.from_csv(exc.write(tmp_path / "e.csv"))
    np.testing.assert_allclose(back(2.5)[0], exc(2.5)[0], atol=1e-6)


def test_identification_on_a_drawn_plant_tracks_near_the_true_model():
    from projctl.apps.experiments.identification import PlantErrors, identification_trial
    from projctl.identification.excitation import design_excitation

    nominal = projctl.mechanisms.load("five-bar")
    errors = PlantErrors(excitation_s=6.0, poses=30)
    exc = design_excitation(nominal, duration=6.0, candidates=3, refine=0)
    row = identification_trial("five-bar", 1, errors, exc)
    assert row["status"] == "ok", row["error"]
    assert row["identified"] <= 1.5 * row["true"]
    assert row["nominal"] >= 3.0 * row["true"]


def test_the_summary_gives_bootstrap_intervals_around_the_median():
    from projctl.apps.experiments.identification import bootstrap_median, summarize

    rng = np.random.default_rng(0)
    x = rng.lognormal(0.0, 0.3, 200)
    med, lo, hi = bootstrap_median(x)
    assert lo < med < hi and med == pytest.approx(np.median(x))
    rows = [{"trial": i, "status": "ok", "nominal": 3 * v, "identified": 1.1 * v, "true": v} for i, v in enumerate(x)]
    s = summarize(rows)
    assert s["nominal_over_true"]["median"] == pytest.approx(3.0)
    assert s["identified_over_true"]["low"] == pytest.approx(1.1)
    assert "warning" not in s
    assert "warning" in summarize(rows[:5])


def test_an_excitation_from_a_near_singular_home_is_refused_saying_so(models_dir):
    import warnings

    from projctl.identification.excitation import design_excitation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (its home moves when its loops close: load_robot says so)
        mech = projctl.load_robot(models_dir / "robot_delta")
    with pytest.raises(IdentificationError, match="too near a singularity"):
        design_excitation(mech, candidates=1, refine=0)


def test_a_file_that_is_not_an_npz_archive_is_refused(tmp_path):
    mech = projctl.mechanisms.load("five-bar")
    bad = tmp_path / "log.npz"
    bad.write_text("not an archive")
    with pytest.raises(InputError, match="not one"):
        read_log(bad, mech)
