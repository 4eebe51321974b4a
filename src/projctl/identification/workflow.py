r"""The whole identification of a robot: calibration, then dynamics, then a validation.

:func:`identify` calibrates the geometry and the encoder offsets from pose measurements
(when given; :mod:`.kinematic`; where the motors are redundant, samples of the experiment
log's readings join them, since the loops must make them agree), then identifies the base inertial parameters and the motor
friction on the calibrated model from the experiment log (:mod:`.dynamic`). The result's
``mechanism`` is the model the controllers should use: :func:`.robotfile.write_robot`
writes it as a robot folder.

:func:`torque_prediction` checks a model against a log it was not identified on: the rms of
Pi tau_a - (Y_a pi + Pi tau_f) per motor [N m], the torque the model fails to predict.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.mechanism import Mechanism
from .data import ExperimentLog, PoseData
from .dynamic import DynamicIdentification, equations, identify_dynamics
from .kinematic import KinematicCalibration, calibrate
from .regressor import base_parameters, standard_parameters


SELF_CALIBRATION_SAMPLES = 400
"""Samples of the experiment log the calibration also reads where the motors are redundant."""


@dataclass
class Identification:
    """Calibration (or None without poses) and dynamic identification of one robot.

    Attributes:
        kinematic: the :class:`.kinematic.KinematicCalibration`, or None.
        dynamic: the :class:`.dynamic.DynamicIdentification`.
        mechanism: the identified model: calibrated placements and offsets, identified
            inertias and friction.
    """

    kinematic: KinematicCalibration | None
    dynamic: DynamicIdentification

    @property
    def mechanism(self) -> Mechanism:
        return self.dynamic.mechanism


def identify(mech: Mechanism, log: ExperimentLog, poses: PoseData | None = None, *, cutoff_hz: float | None = None,
             decimate: int | None = None, friction: bool = True) -> Identification:
    """Calibrate ``mech`` from ``poses`` (if any), then identify its dynamics from ``log``."""
    kin = None
    model = mech
    if poses is not None:
        extra = None
        if mech.n > mech.projection(mech.home).d:  # redundant motors: the log's readings must agree too
            extra = log.q_a[np.linspace(0, log.t.size - 1, SELF_CALIBRATION_SAMPLES).astype(int)]
        kin = calibrate(mech, poses, readings=extra)
        model = kin.mechanism
    base = None
    if kin is not None:  # the base parameters the nominal geometry has (regressor.base_parameters)
        base = base_parameters(model, independent=base_parameters(mech).independent)
    dyn = identify_dynamics(model, log, base=base, cutoff_hz=cutoff_hz, decimate=decimate, friction=friction)
    return Identification(kin, dyn)


def torque_prediction(mech: Mechanism, log: ExperimentLog, cutoff_hz: float | None = None,
                      decimate: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(measured Pi tau_a, predicted, rms per motor [N m], the samples' times [s]) of ``mech``
    on ``log``: the same equations (filtering, decimation) as identification, with the model's
    parameters and friction."""
    log.check(mech)
    eq = equations(mech, log, base_parameters(mech), cutoff_hz, decimate, parameters=standard_parameters(mech))
    n = mech.n
    measured, predicted = eq.y.reshape(-1, n), eq.W[:, 0].reshape(-1, n)
    return measured, predicted, np.sqrt(np.mean((measured - predicted) ** 2, axis=0)), eq.t
