"""Simulation results: time series, summary metrics, saving to .npz and .csv."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._kernels.layout import LOG_FIELDS
from .storage import write_atomic, write_text_atomic


@dataclass
class Results:
    """Time series of one simulation, one row per control sample.

    K samples, N coordinates, n motors, m passive joints, k task rows, r closure rows.

    Attributes:
        t: (K,) time [s].
        q, qdot: (K, N) the plant's true state [rad or m], [rad/s or m/s].
        qhat_p: (K, m) the controller's passive estimate [rad].
        tau_a: (K, n) the motor efforts sent [N m or N, see motor_units].
        x, x_d: (K, k) the task value (true) and its desired value [see task_units].
        phi: (K, r) the plant's closure residual [m, rad].
        tau_par_norm, tangential_error: (K,) ||tau_par|| and the allocation's tangential
            error [N m].
        status: (K,) the allocation status of each step (docs/reliability.md).
        assumption1_margin, actuation_margin, task_margin: (K,) the singular-value margins.
        contact_wrench: (K, 6 per contact) the wrench each contact receives as the controller
            plans it (force [N], moment about the sole's centre [N m], in the contact's axes;
            no columns without contacts).
        task_units: (k,) the unit of each task row, "m" or "rad"
            (:meth:`projctl.model.mechanism.Mechanism.task_units`; empty when unknown).
        motor_units: (n,) the unit of each motor's effort, "N m" or "N" (empty when unknown).
    """

    mechanism: str
    passive: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qhat_p: np.ndarray
    tau_a: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    phi: np.ndarray
    tau_par_norm: np.ndarray
    tangential_error: np.ndarray
    status: np.ndarray
    assumption1_margin: np.ndarray
    actuation_margin: np.ndarray
    task_margin: np.ndarray
    contact_wrench: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    task_units: tuple[str, ...] = ()
    motor_units: tuple[str, ...] = ()
    wall_time_s: float = 0.0
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def tracking_error(self) -> np.ndarray:
        """||x - x_d|| per sample, over every task row (units mixed when the task mixes them;
        :meth:`errors_by_unit` keeps them apart)."""
        return np.linalg.norm(self.x - self.x_d, axis=1)

    @property
    def estimate_error(self) -> np.ndarray:
        """max |qhat_p - q_p| per sample [rad]."""
        if self.qhat_p.shape[1] == 0:
            return np.zeros(len(self))
        return np.abs(self.qhat_p - self.q[:, self.passive]).max(axis=1)

    def metrics(self) -> dict:
        """Summary numbers (plain floats and lists, JSON-ready).

        The tracking error is given per unit, never mixed: ``tracking_error_{rms,max,final}_m``
        over the task's position rows [m] and ``..._rad`` over its angle rows [rad], each key
        only when the task has such rows. Without :attr:`task_units` the rows' unit is
        unknown, and the keys carry none (``tracking_error_rms`` ...). ``effort_peak`` gives
        each motor's largest |tau_a| in its unit (``motor_units``: [N m] revolute, [N]
        prismatic), ``effort_norm_rms`` the rms of ||tau_a||."""
        norm = np.linalg.norm(self.tau_a, axis=1)
        est = self.estimate_error
        errors: dict[str, float] = {}
        if self.task_units:
            for unit, stats in self.errors_by_unit(self.task_units).items():
                errors.update({f"tracking_error_{k}_{unit}": v for k, v in stats.items()})
        else:
            e = self.tracking_error
            errors = {f"tracking_error_{k}": v for k, v in _stats(e, len(self)).items()}
        return {
            "samples": len(self),
            "duration_s": float(self.t[-1] - self.t[0]) if len(self) else 0.0,
            "task_units": list(self.task_units),
            **errors,
            "constraint_violation_max": float(np.abs(self.phi).max()) if self.phi.size else 0.0,
            "motor_units": list(self.motor_units),
            "effort_peak": np.abs(self.tau_a).max(axis=0).tolist() if len(self) else [],
            "effort_norm_rms": float(np.sqrt(np.mean(norm**2))) if len(self) else float("nan"),
            "passive_estimate_error_final_rad": float(est[-1]) if len(self) else float("nan"),
            "passive_estimate_error_max_rad": float(est.max()) if len(self) else float("nan"),
            "clipped_steps": int(np.count_nonzero(self.status == "clipped")),
            "wall_time_s": self.wall_time_s,
        }

    def errors_by_unit(self, units: tuple[str, ...] | list[str]) -> dict[str, dict[str, float]]:
        """The tracking error of the task's rows of each unit apart (``units``: one per row,
        e.g. :meth:`projctl.model.mechanism.Mechanism.task_units`): for "m" and "rad", the rms,
        largest and final ||x - x_d|| of those rows [m] or [rad]. Positions and angles are
        never added together."""
        units = list(units)
        if len(units) != self.x.shape[1]:
            raise ValueError(f"units must give one unit per task row ({self.x.shape[1]}), got {len(units)}")
        out: dict[str, dict[str, float]] = {}
        for unit in dict.fromkeys(units):
            rows = [i for i, u in enumerate(units) if u == unit]
            out[unit] = _stats(np.linalg.norm(self.x[:, rows] - self.x_d[:, rows], axis=1), len(self))
        return out

    def settle_time(self, signal: np.ndarray, threshold: float) -> float:
        """First time [s] after which ``signal`` stays below ``threshold`` (nan if never)."""
        above = np.flatnonzero(signal >= threshold)
        if above.size == 0:
            return float(self.t[0])
        if above[-1] == len(self) - 1:
            return float("nan")
        return float(self.t[above[-1] + 1])

    def arrays(self) -> dict[str, np.ndarray]:
        """The time series by name, in the log's order (:data:`projctl._kernels.layout.LOG_FIELDS`)."""
        return {k: getattr(self, k) for k in LOG_FIELDS}

    def save_npz(self, path: str | Path) -> Path:
        """The log as a compressed .npz, written atomically (:mod:`.storage`)."""
        def write(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, mechanism=np.array(self.mechanism), passive=self.passive,
                                    **self.arrays())  # type: ignore[arg-type]

        return write_atomic(path, write)

    def save_csv(self, path: str | Path) -> Path:
        """One row per sample; vector columns are flattened as name_0, name_1, ... (written atomically)."""
        cols, data = [], []
        for k, v in self.arrays().items():
            v = np.asarray(v)
            if v.ndim == 1:
                cols.append(k)
                data.append(v.reshape(-1, 1))
            else:
                cols += [f"{k}_{i}" for i in range(v.shape[1])]
                data.append(v)
        def write(tmp: Path) -> None:
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(cols)
                for row in zip(*[d for d in data]):
                    w.writerow([x for part in row for x in part])

        return write_atomic(path, write)

    def save_metrics(self, path: str | Path, extra: dict | None = None) -> Path:
        return write_text_atomic(path, json.dumps({**self.metrics(), **(extra or {})}, indent=2))

    @staticmethod
    def load_npz(path: str | Path) -> dict[str, np.ndarray]:
        with np.load(path, allow_pickle=False) as f:
            return dict(f)


def _stats(e: np.ndarray, samples: int) -> dict[str, float]:
    """The rms, largest and final value of a per-sample error (nan without samples)."""
    if not samples:
        return {"rms": float("nan"), "max": float("nan"), "final": float("nan")}
    return {"rms": float(np.sqrt(np.mean(e**2))), "max": float(e.max()), "final": float(e[-1])}
