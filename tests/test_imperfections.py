"""What the real plant adds (simulation/plant.py friction, simulation/actuators.py, the
encoder's differentiated velocities), each checked against a second formulation or by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

import projctl
from projctl import InputError
from projctl.simulation.actuators import Actuators
from projctl.simulation.loop import Encoder
from projctl.simulation.plant import InternalPlant, PlantSettings


def test_friction_compiled_rk4_equals_the_adaptive_python_integration():
    """The compiled RK4 period with friction against scipy's RK45 on the Python dynamics (the
    friction added in Python): two implementations of the same plant."""
    mech = projctl.mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    finals = []
    for adaptive in (False, True):
        plant = InternalPlant(mech, PlantSettings(viscous=0.3, coulomb=0.2, adaptive=adaptive, substeps=4,
                                                  rtol=1e-10, atol=1e-12))
        plant.reset(q0, qd0)
        for _ in range(100):
            plant.advance(np.array([0.5, -0.3, 0.2]), 1e-3)
        finals.append(plant.state())
    np.testing.assert_allclose(finals[0][0], finals[1][0], atol=1e-8)
    np.testing.assert_allclose(finals[0][1], finals[1][1], atol=1e-6)


def test_friction_dissipates_the_free_motion():
    """No motor torque: viscous friction takes the kinetic energy 1/2 qdot^T M qdot down, and its
    rate at the start is -b |qdot|^2 (the power of -b qdot), to first order."""
    mech = projctl.mechanisms.load("aghili-slider")
    mech.model.gravity.linear = np.zeros(3)
    mech.reload()
    q0, qd0 = mech.initial_state()
    b = 0.5

    def energy(plant):
        q, v = plant.state()
        st = mech.evaluate(q, v, tasks=False)
        return 0.5 * v @ st.M @ v

    free = InternalPlant(mech, PlantSettings(substeps=10))
    damped = InternalPlant(mech, PlantSettings(viscous=b, substeps=10))
    for p in (free, damped):
        p.reset(q0, qd0)
    e0 = energy(free)
    dt = 1e-4
    free.advance(np.zeros(mech.n), dt)
    damped.advance(np.zeros(mech.n), dt)
    rate = (energy(damped) - energy(free)) / dt
    assert rate == pytest.approx(-b * qd0 @ qd0, rel=2e-2)
    for _ in range(200):
        damped.advance(np.zeros(mech.n), 1e-3)
    assert energy(damped) < 0.7 * e0


def test_bad_friction_is_refused():
    with pytest.raises(InputError, match="viscous friction"):
        PlantSettings(viscous=-1.0)
    with pytest.raises(InputError, match="coulomb friction"):
        PlantSettings(coulomb="a lot")
    with pytest.raises(InputError, match="entries for 4 coordinates"):
        PlantSettings(viscous=(0.1, 0.2)).friction(4)


def test_actuators_by_hand():
    act = Actuators(torque_constant_error=(0.1, -0.2), delay=2)
    act.reset(2)
    out = [act.apply(np.array([1.0, 1.0]) * (k + 1)) for k in range(4)]
    np.testing.assert_allclose(out[0], [0.0, 0.0])  # nothing has arrived yet
    np.testing.assert_allclose(out[1], [0.0, 0.0])
    np.testing.assert_allclose(out[2], [1.1, 0.8])  # the first command, two periods late, scaled
    np.testing.assert_allclose(out[3], [2.2, 1.6])
    noisy = Actuators(torque_noise=0.5, seed=3)
    noisy.reset(2)
    a = np.array([noisy.apply(np.zeros(2)) for _ in range(4000)])
    assert a.std() == pytest.approx(0.5, rel=0.05)
    noisy.reset(2)
    np.testing.assert_array_equal(noisy.apply(np.zeros(2)), a[0])  # seeded: the same again
    for bad, match in [({"delay": -1}, "delay"), ({"delay": 1.5}, "delay"),
                       ({"torque_constant_error": -1.0}, "torque_constant"), ({"torque_noise": -0.1}, "torque_noise")]:
        with pytest.raises(InputError, match=match):
            Actuators(**bad)


def test_differentiated_velocity_by_hand():
    """Positions on a ramp of slope 2 rad/s: the backward difference reads 2 exactly; the filter
    approaches it as 1 - (1 - g)^k, g = 1 - exp(-2 pi f T)."""
    dt, f = 1e-3, 50.0
    enc = Encoder(velocity="differentiate", velocity_filter_hz=f)
    enc.reset(np.zeros(1), np.zeros(1), dt)
    g = 1.0 - math.exp(-2.0 * math.pi * f * dt)
    readings = [enc.read(np.array([2.0 * k * dt]), np.array([99.0]))[1][0] for k in range(20)]
    assert readings[0] == 0.0  # the first sample has no previous one: the initial velocity
    for k in range(1, 20):
        assert readings[k] == pytest.approx(2.0 * (1.0 - (1.0 - g) ** k), rel=1e-9)
    raw = Encoder(velocity="differentiate", resolution=0.01)
    raw.reset(np.zeros(1), np.zeros(1), dt)
    raw.read(np.array([0.0]), np.zeros(1))
    _, v = raw.read(np.array([0.0149]), np.zeros(1))  # quantized to 0.01: one count in one period
    assert v[0] == pytest.approx(0.01 / dt)
    with pytest.raises(InputError, match="encoder velocity"):
        Encoder(velocity="guess")


def test_a_closed_loop_with_every_imperfection_stays_finite_and_bounded():
    mech = projctl.mechanisms.load("aghili-slider")
    q0, qd0 = mech.initial_state()
    from projctl.apps.experiments.paper import desired_path

    ctrl = projctl.TrackingController(mech.perturbed(0.1, seed=1, com=0.005), desired_path(), 480, 45,
                                      allocation="bounded", torque_limit=3.2)
    res = projctl.simulate(mech, ctrl, 1.0, q0=q0, qdot0=qd0,
                           settings=PlantSettings(viscous=0.05, coulomb=0.05),
                           encoder=Encoder(resolution=2 * math.pi / 4096, velocity="differentiate",
                                           velocity_filter_hz=200.0),
                           transmission=Actuators(0.05, delay=1, torque_noise=0.01, seed=2))
    assert np.all(np.isfinite(res.tau_a)) and np.all(np.abs(res.tau_a) <= 3.2)
    e = np.linalg.norm(res.x - res.x_d, axis=1)
    assert 1e-5 < e.max() < 0.02
