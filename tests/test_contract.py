"""The contract, property-based: arbitrary inputs of the wrong type, shape or value, given to each
public entry point, give a correct result or a projctl exception (never another exception type),
and never a NaN or an over-limit torque (docs/reliability.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import projctl
from projctl import ProjctlError

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

numbers = st.one_of(st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1.0, 3.2]))
arrays = hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=5),
                    elements=st.floats(allow_nan=True, allow_infinity=True, width=64))
junk = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=4), st.complex_numbers(max_magnitude=10),
                 st.lists(numbers, max_size=6), st.lists(st.lists(numbers, max_size=3), max_size=3), arrays,
                 st.dictionaries(st.text(max_size=3), numbers, max_size=2))
vectors = st.one_of(junk, hnp.arrays(np.float64, st.integers(0, 6), elements=st.floats(-10, 10)))


def _torque_is_safe(tau: np.ndarray, limit) -> None:
    assert np.all(np.isfinite(tau)), tau
    if limit is not None:
        assert np.all(np.abs(tau) <= np.broadcast_to(limit, tau.shape) * (1 + 1e-12)), (tau, limit)


@pytest.fixture(scope="module")
def setup():
    mech = projctl.mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    path = projctl.Sinusoid([-0.075, 0.12], [0.225, 0.0], np.pi, np.pi / 9)
    return mech, path, q0, qd0


@SETTINGS
@given(A=junk, active=junk)
def test_projection(A, active):
    try:
        p = projctl.Projection(A, active)
    except ProjctlError:
        return
    np.testing.assert_allclose(p.P @ p.P, p.P, atol=1e-9)


@SETTINGS
@given(tau_par=vectors, tau_max=junk, method=st.one_of(junk, st.sampled_from(["min-norm", "bounded", "min-max",
                                                                                "auto"])))
def test_allocation(tau_par, tau_max, method):
    p = projctl.Projection(np.array([[0.11, 0.004, 0.115, 0.03], [1.0, 1.0, 1.0, 1.0]]), 3)
    try:
        alloc = p.actuator_torque(tau_par, tau_max=tau_max, method=method)
    except ProjctlError:
        return
    _torque_is_safe(alloc.tau_a, None if tau_max is None else np.asarray(tau_max, dtype=float))


@SETTINGS
@given(q=vectors, qdot=vectors)
def test_evaluate(setup, q, qdot):
    mech = setup[0]
    try:
        st_ = mech.evaluate(q, qdot)
    except ProjctlError:
        return
    assert np.all(np.isfinite(st_.M))


@SETTINGS
@given(Kp=junk, Kd=junk, limit=junk, rate=junk, damping=junk)
def test_controller_construction(setup, Kp, Kd, limit, rate, damping):
    mech, path, q0, qd0 = setup
    try:
        ctrl = projctl.TrackingController(mech, path, Kp=Kp, Kd=Kd, allocation="bounded" if limit is not None
                                          else "min-norm", torque_limit=limit, rate=rate, damping=damping)
    except ProjctlError:
        return
    _torque_is_safe(ctrl.torque(0.0, q0, qd0).tau_a, ctrl.torque_limit)


@SETTINGS
@given(t=st.one_of(junk, st.floats(0.0, 10.0)), q_a=vectors, qdot_a=vectors,
       limit=st.one_of(st.none(), st.floats(0.1, 5.0)))
def test_update(setup, t, q_a, qdot_a, limit):
    mech, path, q0, qd0 = setup
    ctrl = projctl.TrackingController(mech, path, allocation="bounded" if limit else "min-norm", torque_limit=limit)
    ctrl.reset(q0[mech.active], q0[mech.passive])
    for args in ((t, q_a, qdot_a), (t, q0[mech.active], qdot_a), (t, q_a, qd0[mech.active])):
        try:
            out = ctrl.update(*args)
        except ProjctlError:
            continue
        _torque_is_safe(out.tau_a, limit)
    # A rejected sample leaves it usable.
    later = (float(t) if isinstance(t, (int, float)) and math.isfinite(t) and not isinstance(t, bool) else 0.0) + 1.0
    _torque_is_safe(ctrl.update(later, q0[mech.active], qd0[mech.active]).tau_a, limit)


@SETTINGS
@given(t=junk, q=vectors, qdot=vectors)
def test_torque(setup, t, q, qdot):
    mech, path, q0, qd0 = setup
    ctrl = projctl.TrackingController(mech, path, allocation="bounded", torque_limit=3.2)
    try:
        out = ctrl.torque(t, q, qdot)
    except ProjctlError:
        return
    _torque_is_safe(out.tau_a, 3.2)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(duration=st.one_of(junk, st.floats(0.0, 0.01)), rate=st.one_of(junk, st.floats(100.0, 2000.0)),
       divergence=junk, q0=vectors)
def test_simulate(setup, duration, rate, divergence, q0):
    mech, path, _, _ = setup
    ctrl = projctl.TrackingController(mech, path, allocation="bounded", torque_limit=3.2)
    if isinstance(duration, (int, float)) and not isinstance(duration, bool) and math.isfinite(duration) \
            and isinstance(rate, (int, float)) and math.isfinite(rate) and duration * rate > 50:
        return  # a long valid run: not what this test is about
    try:
        res = projctl.simulate(mech, ctrl, duration, rate, q0=q0, divergence=divergence)
    except ProjctlError:
        return
    _torque_is_safe(res.tau_a, 3.2)


KEYS = ["name_mot", "closed_loop", "type", "closures", "tasks", "gravity", "home", "torque_limit", "joint_name",
        "joint_type", "urdf", "friction", "encoder_offset", "torque_constant"]
URDF = ('<robot name="r"><link name="base"/>'
        '<link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
        '</inertial></link><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>')
yaml_values = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=False),
                                     st.sampled_from(["j1", "l1", "3d", "6d", "base", "SPHERICAL"])),
                           lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                   st.dictionaries(st.sampled_from(["frame", "frames", "joints",
                                                                                    "translation", "x", "viscous",
                                                                                    "coulomb"]), inner,
                                                                   max_size=2)), max_leaves=6)


@pytest.mark.filterwarnings("ignore:.*keys projctl does not read")  # drawn keys may be misplaced ones
@settings(max_examples=60, deadline=None)
@given(content=st.one_of(st.dictionaries(st.sampled_from(KEYS), yaml_values, max_size=5),
                         yaml_values, st.text(max_size=20)))
def test_robot_files(tmp_path_factory, content):
    folder = tmp_path_factory.mktemp("robot")
    (folder / "robot.urdf").write_text(URDF)
    text = content if isinstance(content, str) else yaml.safe_dump(content)
    (folder / "robot.yaml").write_text(text)
    try:
        projctl.load_robot(folder)
    except ProjctlError:
        pass


@SETTINGS
@given(q=vectors, qdot=st.one_of(st.none(), vectors), q_a=vectors)
def test_project_and_assemble(setup, q, qdot, q_a):
    mech = setup[0]
    for call in (lambda: mech.project(q, qdot), lambda: mech.assemble(q_a, None if qdot is None else q_a)):
        try:
            state = call()
        except ProjctlError:
            continue
        assert np.linalg.norm(mech.phi(state.q)) < 1e-8  # a consistent state, or an exception


@SETTINGS
@given(setpoint=junk, center=junk, amplitude=junk, x1=junk, duration=junk, name=junk, method=junk, K=junk)
def test_other_constructors(setup, setpoint, center, amplitude, x1, duration, name, method, K):
    mech, _, q0, qd0 = setup
    calls = [
        lambda: projctl.SetpointController(mech, setpoint).torque(0.0, q0, qd0).tau_a,
        lambda: projctl.Sinusoid(center, amplitude, 1.0, 0.0)(0.5),
        lambda: projctl.MinimumJerk(center, x1, duration)(0.2),
        lambda: projctl.mechanisms.load(name),
        lambda: projctl.PassiveJointEstimator(mech, method, K=K),
        lambda: projctl.Encoder(resolution=duration, noise=amplitude),
        lambda: projctl.PlantSettings(alpha=duration, substeps=name),
    ]
    for call in calls:
        try:
            out = call()
        except ProjctlError:
            continue
        if isinstance(out, np.ndarray):
            assert np.all(np.isfinite(out))
