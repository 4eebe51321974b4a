"""MuJoCo as an independent plant: its dynamics against Pinocchio, and closed-loop agreement."""

from __future__ import annotations

import json

import numpy as np
import pytest

import projctl
from projctl.apps.cli import main
from projctl.simulation.mjcf import to_mjcf
from projctl.simulation.mujoco_plant import MujocoPlant


mujoco = pytest.importorskip("mujoco")

BUILTINS = projctl.mechanisms.names()


@pytest.mark.parametrize("name", BUILTINS)
def test_mujoco_dynamics_match_pinocchio(name, on_manifold_state):
    mech = projctl.mechanisms.load(name)
    plant = MujocoPlant(mech)
    for seed in range(3):
        q, qdot = on_manifold_state(mech, seed)
        plant.reset(q, qdot)
        st = mech.evaluate(q, qdot)
        dyn = plant.dynamics(q, qdot)
        # The tree block of M and the bias C qdot + g, from MuJoCo's own algorithms.
        np.testing.assert_allclose(dyn["M"], st.M, atol=1e-6, rtol=1e-6)
        # massless intermediate bodies get 1e-6 kg in MJCF (MIN_MASS): 1e-5 N m of gravity at most
        np.testing.assert_allclose(dyn["bias"], st.h, atol=1e-5, rtol=1e-6)
        # Constraint rows: MuJoCo's equality rows annihilate the consistent velocity
        # (carriage joints included), and leave the same number of degrees of freedom.
        # A legged mechanism's contacts are the floor's, not equalities: its equality rows are
        # its loops', and leave the degrees of freedom of the loops alone.
        mujoco.mj_forward(plant.model, plant.data)
        J = plant.data.efc_J.reshape(plant.data.nefc, plant.model.nv)
        equality = plant.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        J = J[equality]
        d = st.projection.d
        if mech.contacts:
            loops = mech.with_model(mech.model, closures=mech.loops)
            d = loops.projection(q).d
        np.testing.assert_allclose(J @ plant.data.qvel, 0.0, atol=1e-9)
        assert plant.model.nv - np.linalg.matrix_rank(J, tol=1e-9) == d
        assert np.abs(plant.data.efc_pos[equality]).max() < 1e-12


def test_paper_path_on_mujoco_agrees_with_internal_plant(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    runs = {}
    for plant in ("internal", "mujoco"):
        ctrl = projctl.TrackingController(mech, path, 480, 45, law="consistent")
        runs[plant] = projctl.simulate(mech, ctrl, 3.0, 1000.0, q0, qd0, plant=plant)
    mj, ip = runs["mujoco"], runs["internal"]
    dx = np.abs(mj.x - ip.x).max()
    dtau = np.abs(mj.tau_a - ip.tau_a).max()
    print(f"largest difference: x_A {dx:.3g} m, tau_a {dtau:.3g} N m; MuJoCo |phi| {np.abs(mj.phi).max():.3g}")
    assert mj.tracking_error.max() < 1e-3
    assert dx < 1e-3
    assert dtau < 0.1
    assert np.abs(mj.phi).max() < 1e-6  # the soft equality constraints stay stiff


def test_bounded_and_estimator_on_mujoco(paper_setup):
    mech, path, q0, qd0 = paper_setup()
    ctrl = projctl.TrackingController(mech, path, 480, 45, allocation="bounded", torque_limit=3.2)
    res = projctl.simulate(mech, ctrl, 1.0, 1000.0, q0, qd0, plant="mujoco", qhat_p0=q0[3:] + np.deg2rad(5))
    assert np.abs(res.tau_a).max() <= 3.2
    assert res.tracking_error.max() < 1e-3
    assert res.estimate_error[res.t > 0.2].max() < 1e-4


@pytest.mark.parametrize("name", ["five-bar", "three-leg", "delta"])
def test_other_builtins_track_on_mujoco(name):
    from projctl.apps.motions import default_motion

    mech = projctl.mechanisms.load(name)
    traj, _, q0, qd0 = default_motion(mech)
    ctrl = projctl.TrackingController(mech, traj, 400, 40)
    res = projctl.simulate(mech, ctrl, 0.5, 1000.0, q0, qd0, plant="mujoco")
    assert res.tracking_error.max() < 1e-3
    assert np.abs(res.phi).max() < 1e-5


FIVE_BAR_MJCF = """
<mujoco model="user five-bar">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.0005" integrator="RK4" gravity="0 -9.81 0"><flag contact="disable"/></option>
  <worldbody>
    <body pos="-0.1 0 0">
      <joint name="m1" type="hinge" axis="0 0 1"/>
      <inertial pos="0.1 0 0" mass="0.3" diaginertia="0.001 0.001 0.001"/>
      <body pos="0.2 0 0">
        <joint name="p1" type="hinge" axis="0 0 1"/>
        <inertial pos="0.125 0 0" mass="0.25" diaginertia="0.0013020833 0.0013020833 0.0013020833"/>
        <body name="tip1" pos="0.25 0 0">
          <inertial pos="0 0 0" mass="0.1" diaginertia="1e-9 1e-9 1e-9"/><site name="s1"/>
        </body>
      </body>
    </body>
    <body pos="0.1 0 0">
      <joint name="m2" type="hinge" axis="0 0 1"/>
      <inertial pos="0.1 0 0" mass="0.3" diaginertia="0.001 0.001 0.001"/>
      <body name="link2b" pos="0.2 0 0">
        <joint name="p2" type="hinge" axis="0 0 1"/>
        <inertial pos="0.125 0 0" mass="0.25" diaginertia="0.0013020833 0.0013020833 0.0013020833"/>
        <site name="s2" pos="0.25 0 0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect site1="s1" site2="s2" solref="0.001 1" solimp="0.9999 0.9999 0.001"/>
  </equality>
  <actuator>
    <motor joint="m1" gear="2"/>
    <motor joint="m2" gear="2"/>
  </actuator>
</mujoco>
"""


def test_users_own_mjcf_as_plant(tmp_path, on_manifold_state):
    """A hand-written MJCF (nested tip body, gear 2, no sensors) with the built-in Mechanism."""
    mech = projctl.mechanisms.load("five-bar")
    path = tmp_path / "five_bar.xml"
    path.write_text(FIVE_BAR_MJCF)
    plant = MujocoPlant(mech, xml=path)
    np.testing.assert_array_equal(plant.gear, [2.0, 2.0])
    q, qdot = on_manifold_state(mech, 0)
    plant.reset(q, qdot)
    dyn = plant.dynamics(q, qdot)
    np.testing.assert_allclose(dyn["M"], mech.evaluate(q, qdot).M, atol=1e-6)
    from projctl.apps.motions import default_motion

    traj, _, q0, qd0 = default_motion(mech)
    ctrl = projctl.TrackingController(mech, traj, 400, 40)
    res = projctl.simulate(mech, ctrl, 0.5, 1000.0, q0, qd0, plant=plant)
    assert res.tracking_error.max() < 1e-3


def test_generated_mjcf_loads_and_names_sensors_on_active_joints_only():
    mech = projctl.mechanisms.load("aghili-slider")
    m = mujoco.MjModel.from_xml_string(to_mjcf(mech))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(m.nsensor)]
    assert sorted(names) == sorted([f"pos_q{i}" for i in (1, 2, 3)] + [f"vel_q{i}" for i in (1, 2, 3)])
    assert m.nu == 3 and m.neq == 1


def test_cli_simulate_on_mujoco(tmp_path):
    out = tmp_path / "mj"
    assert main(["simulate", "aghili-slider", "--plant", "mujoco", "--duration", "0.3", "--out", str(out),
                 "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["plant"] == "mujoco" and m["tracking_error_max_m"] < 1e-3


def test_offscreen_rendering_or_fallback_writes_the_animation(tmp_path):
    """With the MuJoCo plant the GIF comes from MuJoCo's offscreen renderer (EGL, in a child
    process) when a GL context exists, else from the matplotlib drawing; either way it is
    written and this process survives."""
    from PIL import Image

    from projctl.apps.experiments.aghili import run_one
    from projctl.apps.experiments.figures import animate
    from projctl.simulation.mujoco_plant import render_gif

    run = run_one("consistent", 0.3, 1000.0, False, plant="mujoco")
    gif = Image.open(animate({"consistent": run}, tmp_path))
    assert gif.n_frames >= 5
    direct = tmp_path / "direct.gif"
    if render_gif(MujocoPlant(run.controller.mechanism), run.results.q[:3], direct, width=64, height=48):
        frames = Image.open(direct)
        assert frames.n_frames == 3 and frames.size == (64, 48)
        assert np.asarray(frames.convert("L")).max() > 0


def test_mujoco_log_is_written_outside_the_working_directory(tmp_path, monkeypatch):
    """An unstable step makes MuJoCo log a warning; the log lands in projctl's temporary
    folder, not as MUJOCO_LOG.TXT in the working directory (often a repository)."""
    from projctl.simulation.mujoco_plant import MUJOCO_LOG

    if not hasattr(mujoco, "MjLogConfig"):
        pytest.skip("this MuJoCo has no MjLogConfig: it always logs to the working directory")
    monkeypatch.chdir(tmp_path)
    plant = MujocoPlant(projctl.mechanisms.load("five-bar"))
    before = MUJOCO_LOG.stat().st_size if MUJOCO_LOG.exists() else 0
    plant.data.qvel[:] = np.inf  # a non-finite state: MuJoCo warns and resets
    mujoco.mj_step(plant.model, plant.data)
    assert plant.data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number > 0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert MUJOCO_LOG.stat().st_size > before
