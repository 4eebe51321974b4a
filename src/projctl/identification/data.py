r"""The data of an identification experiment, and the files they are read from.

Two kinds of data (docs/identification.md gives the format with examples):

* an **experiment log** (:class:`ExperimentLog`): time t [s], the motors' encoder readings
  [rad] (m for a prismatic motor) and the motors' torques [N m] (commanded, or current times
  torque constant), sampled at a steady rate. Optionally the velocities [rad/s] and
  accelerations [rad/s^2] where the drive measures them (otherwise they are differentiated
  from the readings by zero-phase filtering).

  - npz: arrays ``t`` (T), ``q_a`` (T x n), ``tau_a`` (T x n), optionally ``qdot_a``,
    ``qddot_a``. A ``projctl simulate`` log (``log.npz``: ``t``, ``q``, ``tau``) is read
    too: its active columns are the readings.
  - CSV: a header ``t, q_<motor>..., tau_<motor>...`` (and optionally ``qdot_<motor>``,
    ``qddot_<motor>``), one row per sample.
  - Currents [A] instead of torques: ``i_<motor>`` columns (npz: ``i_a``); the torque
    constants are then identified too, relative to the first motor's nominal one (the
    robot file's ``torque_constant``): a common scale of all the torques is not identifiable
    without a known load.

* **pose measurements** (:class:`PoseData`): at K instants, the encoder readings and an
  external measurement of one frame: its world position [m] (columns ``x, y, z``, or a
  subset) and optionally its rotation vector log3(R) [rad] (``rx, ry, rz``), with the
  noise levels of the sensor and of the encoders.

  - npz: ``q_a`` (K x n), ``position`` (K x 3, or the measured components), optionally
    ``rotation``, ``frame`` (the frame's name), ``noise`` [m], ``rotation_noise`` [rad],
    ``encoder_noise`` [rad].
  - CSV: a header ``q_<motor>..., x, y, z[, rx, ry, rz]``; the frame and the noise levels
    are arguments (the command line's ``--frame``, ``--pose-noise``).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.frames import FrameTask
from ..model.mechanism import Mechanism

MIN_SAMPLES = 50
"""The fewest samples an experiment log may have."""
DEFAULT_POSE_NOISE = 5e-5
"""The default noise of a position measurement [m] (a laser tracker: 0.05 mm)."""
DEFAULT_ROTATION_NOISE = 1e-4
"""The default noise of a rotation measurement [rad]."""
DEFAULT_ENCODER_NOISE = 1e-4
"""The default noise of an encoder reading [rad] (a 14-bit encoder's quantization is 1.1e-4 rad rms)."""


@dataclass
class ExperimentLog:
    """An identification experiment (see the module docstring).

    Attributes:
        t: sample times [s], strictly increasing, steady rate.
        q_a: encoder readings, T x n [rad] (m).
        tau_a: motor torques, T x n [N m] (N), or their currents [A] with ``currents``.
        qdot_a, qddot_a: measured velocities and accelerations, or None (differentiated).
        source: where it was read from (for messages).
    """

    t: np.ndarray
    q_a: np.ndarray
    tau_a: np.ndarray
    qdot_a: np.ndarray | None = None
    qddot_a: np.ndarray | None = None
    source: str = "log"
    currents: bool = False
    """Whether ``tau_a`` holds the motors' currents [A] rather than torques: identification
    then also estimates the torque constants (relative to the first motor's nominal one)."""

    def check(self, mech: Mechanism) -> None:
        """Raise InputError unless the log fits ``mech``: n columns, finite, sorted, enough samples."""
        n = mech.n
        where = self.source
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1:
            raise InputError(f"{where}: t must be one column of times [s], got shape {t.shape}")
        if t.size < MIN_SAMPLES:
            raise InputError(f"{where}: {t.size} samples are too few to identify anything; record at least "
                             f"{MIN_SAMPLES} (a 10 s excitation at 1 kHz is 10000)")
        if not np.all(np.isfinite(t)):
            raise InputError(f"{where}: t has non-finite entries (first at row {int(np.argmin(np.isfinite(t)))})")
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            raise InputError(f"{where}: t must increase strictly (row {int(bad[0]) + 1}: {t[bad[0]]} then "
                             f"{t[bad[0] + 1]}); sort the log by time and drop repeated samples")
        dt = np.diff(t)
        if dt.max() > 1.5 * np.median(dt):
            raise InputError(f"{where}: the sampling is not steady (steps from {dt.min():.3g} s to {dt.max():.3g} s); "
                             "identification filters at a fixed rate: resample the log")
        for name in ("q_a", "tau_a", "qdot_a", "qddot_a"):
            v = getattr(self, name)
            if v is None:
                continue
            v = np.asarray(v, dtype=float)
            if v.shape != (t.size, n):
                raise InputError(f"{where}: {name} must be {t.size} x {n} (one column per motor of {mech.name!r}: "
                                 f"{mech.active_names}), got shape {v.shape}")
            if not np.all(np.isfinite(v)):
                row = int(np.flatnonzero(~np.all(np.isfinite(v), axis=1))[0])
                raise InputError(f"{where}: {name} has NaN or inf entries (first at row {row}); remove those samples")
            setattr(self, name, v)
        self.t = t
        if (self.qdot_a is None) != (self.qddot_a is None):
            raise InputError(f"{where}: give both qdot_a and qddot_a, or neither (then both are differentiated)")


@dataclass
class PoseData:
    """Measured poses of one frame (see the module docstring).

    Attributes:
        readings: K x n encoder readings [rad].
        values: K x c measured components: the position's (``translation``) [m], then the
            rotation vector's (``rotation``) [rad].
        frame: the measured frame.
        translation, rotation: which components (0 = x, 1 = y, 2 = z).
        noise, rotation_noise, encoder_noise: standard deviations [m], [rad], [rad].
    """

    readings: np.ndarray
    values: np.ndarray
    frame: str
    translation: tuple[int, ...] = (0, 1, 2)
    rotation: tuple[int, ...] = ()
    noise: float = DEFAULT_POSE_NOISE
    rotation_noise: float = DEFAULT_ROTATION_NOISE
    encoder_noise: float = DEFAULT_ENCODER_NOISE
    source: str = "poses"

    def check(self, mech: Mechanism) -> None:
        """Raise InputError unless the poses fit ``mech``: its motors, one of its frames, finite values."""
        where = self.source
        if not mech.model.existFrame(self.frame):
            raise InputError(f"{where}: frame {self.frame!r} is not a frame of {mech.name!r}; its frames are "
                             f"{[f.name for f in mech.model.frames][1:]} (the command line's --frame)")
        c = len(self.translation) + len(self.rotation)
        if c == 0:
            raise InputError(f"{where}: the poses measure no component; give position and/or rotation columns")
        r = np.asarray(self.readings, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if r.ndim != 2 or r.shape[1] != mech.n:
            raise InputError(f"{where}: the encoder readings must be K x {mech.n} (one column per motor: "
                             f"{mech.active_names}), got shape {r.shape}")
        if v.shape != (r.shape[0], c):
            raise InputError(f"{where}: the measurements must be {r.shape[0]} x {c} (components "
                             f"{[('x', 'y', 'z')[i] for i in self.translation] + [('rx', 'ry', 'rz')[i] for i in self.rotation]}), "
                             f"got shape {v.shape}")
        if r.shape[0] < 1:
            raise InputError(f"{where}: no pose measured")
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(v))):
            raise InputError(f"{where}: the poses have NaN or inf entries; remove those rows")
        for name in ("noise", "rotation_noise", "encoder_noise"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InputError(f"{where}: {name} must be a positive standard deviation, got {value!r}")
        self.readings, self.values = r, v


def _csv(path: Path) -> tuple[list[str], np.ndarray]:
    try:
        with path.open(newline="") as fh:
            rows = [row for row in csv.reader(fh) if row and not row[0].startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot be read as a CSV text file ({exc})") from exc
    if len(rows) < 2:
        raise InputError(f"{path}: a CSV needs a header row and at least one row of numbers")
    header = [h.strip() for h in rows[0]]
    try:
        values = np.array([[float(x) for x in row] for row in rows[1:]])
    except ValueError as exc:
        raise InputError(f"{path}: every row after the header must be numbers ({exc})") from exc
    if values.ndim != 2 or values.shape[1] != len(header):
        raise InputError(f"{path}: every row must have the header's {len(header)} columns")
    return header, values


def _columns(path: Path, header: list[str], values: np.ndarray, prefix: str, motors: list[str],
             required: bool) -> np.ndarray | None:
    names = [f"{prefix}_{m}" for m in motors]
    present = [nm in header for nm in names]
    if not any(present):
        if required:
            raise InputError(f"{path}: missing the columns {names} (one per motor)")
        return None
    if not all(present):
        missing = [nm for nm, ok in zip(names, present) if not ok]
        raise InputError(f"{path}: missing the columns {missing}")
    return values[:, [header.index(nm) for nm in names]]


def _npz(path: Path) -> dict[str, np.ndarray]:
    import zipfile

    if not zipfile.is_zipfile(path):
        raise InputError(f"{path}: cannot be read as an npz archive (it is not one: np.savez writes them)")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: np.asarray(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(f"{path}: cannot be read as an npz archive ({exc})") from exc


def read_log(path: str | Path, mech: Mechanism) -> ExperimentLog:
    """Read an experiment log (npz or CSV; the module docstring gives the format) for ``mech``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"data must be an experiment log file (npz or CSV), got {str(path)!r}: no such file")
    if path.suffix == ".npz":
        d = _npz(path)
        if "q_a" in d:
            q_a = d["q_a"]
        elif "q" in d and d["q"].ndim == 2 and d["q"].shape[1] == mech.N:
            q_a = d["q"][:, mech.active]  # a projctl simulate log: the true motor angles
        else:
            raise InputError(f"{path}: needs arrays t, q_a and tau_a (or a projctl simulate log's t, q, tau)")
        tau = d.get("tau_a", d.get("tau", d.get("i_a")))
        if "t" not in d or tau is None:
            raise InputError(f"{path}: needs arrays t, q_a and tau_a or i_a (or a projctl simulate log's t, q, tau)")
        log = ExperimentLog(d["t"], q_a, tau, d.get("qdot_a"), d.get("qddot_a"), source=str(path),
                            currents="tau_a" not in d and "tau" not in d)
    else:
        header, values = _csv(path)
        if "t" not in header:
            raise InputError(f"{path}: the header needs a 't' column [s]")
        motors = mech.active_names
        currents = f"tau_{motors[0]}" not in header and f"i_{motors[0]}" in header
        log = ExperimentLog(values[:, header.index("t")], _columns(path, header, values, "q", motors, True),
                            _columns(path, header, values, "i" if currents else "tau", motors, True),
                            _columns(path, header, values, "qdot", motors, False),
                            _columns(path, header, values, "qddot", motors, False), source=str(path),
                            currents=currents)
    log.check(mech)
    return log


def read_poses(path: str | Path, mech: Mechanism, frame: str | None = None, noise: float | None = None,
               encoder_noise: float | None = None) -> PoseData:
    """Read pose measurements (npz or CSV) for ``mech``; ``frame`` and the noise levels
    override the file's (a CSV has none: the frame defaults to the mechanism's first frame task's)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"poses must be a measurement file (npz or CSV), got {str(path)!r}: no such file")
    axes = ("x", "y", "z")
    if path.suffix == ".npz":
        d = _npz(path)
        if "q_a" not in d or "position" not in d:
            raise InputError(f"{path}: needs arrays q_a (K x n encoder readings) and position (K x 3 [m])")
        pos = np.atleast_2d(d["position"])
        rot = np.atleast_2d(d["rotation"]) if "rotation" in d else np.zeros((pos.shape[0], 0))
        translation = tuple(int(i) for i in d["translation"]) if "translation" in d else tuple(range(pos.shape[1]))
        rotation = tuple(int(i) for i in d["rotation_components"]) if "rotation_components" in d else tuple(
            range(rot.shape[1]))
        data = PoseData(np.atleast_2d(d["q_a"]), np.hstack([pos, rot]),
                        str(d["frame"]) if "frame" in d else "", translation, rotation,
                        float(d["noise"]) if "noise" in d else DEFAULT_POSE_NOISE,
                        float(d["rotation_noise"]) if "rotation_noise" in d else DEFAULT_ROTATION_NOISE,
                        float(d["encoder_noise"]) if "encoder_noise" in d else DEFAULT_ENCODER_NOISE, str(path))
    else:
        header, values = _csv(path)
        readings = _columns(path, header, values, "q", mech.active_names, True)
        translation = tuple(i for i, a in enumerate(axes) if a in header)
        rotation = tuple(i for i, a in enumerate(axes) if f"r{a}" in header)
        cols = [header.index(axes[i]) for i in translation] + [header.index(f"r{axes[i]}") for i in rotation]
        data = PoseData(readings, values[:, cols], "", translation, rotation, source=str(path))
    if frame is not None:
        data.frame = frame
    if not data.frame:
        data.frame = default_frame(mech)
    if noise is not None:
        data.noise = noise
    if encoder_noise is not None:
        data.encoder_noise = encoder_noise
    data.check(mech)
    return data


def default_frame(mech: Mechanism) -> str:
    """The frame of the mechanism's first frame task, the frame a tracker usually measures."""
    for t in mech.tasks.values():
        if isinstance(t, FrameTask):
            return t.frame_a
    raise InputError(f"{mech.name!r} has no frame task: name the measured frame (--frame)")


def write_log(path: str | Path, log: ExperimentLog, mech: Mechanism) -> Path:
    """Write an experiment log as npz or CSV (by the suffix of ``path``)."""
    path = Path(path)
    if path.suffix == ".npz":
        arrays = {"t": log.t, "q_a": log.q_a, ("i_a" if log.currents else "tau_a"): log.tau_a}
        if log.qdot_a is not None:
            arrays.update(qdot_a=log.qdot_a, qddot_a=log.qddot_a)
        np.savez(path, **arrays)
        return path
    motors = mech.active_names
    header = ["t"] + [f"q_{m}" for m in motors] + [f"{'i' if log.currents else 'tau'}_{m}" for m in motors]
    cols = [log.t[:, None], log.q_a, log.tau_a]
    np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    return path


def write_poses(path: str | Path, poses: PoseData, mech: Mechanism) -> Path:
    """Write pose measurements as npz (with the frame and noise levels) or CSV (by the suffix)."""
    path = Path(path)
    nt = len(poses.translation)
    if path.suffix == ".npz":
        np.savez(path, q_a=poses.readings, position=poses.values[:, :nt], rotation=poses.values[:, nt:],
                 translation=np.array(poses.translation), rotation_components=np.array(poses.rotation),
                 frame=np.array(poses.frame), noise=poses.noise, rotation_noise=poses.rotation_noise,
                 encoder_noise=poses.encoder_noise)
        return path
    axes = ("x", "y", "z")
    header = [f"q_{m}" for m in mech.active_names] + [axes[i] for i in poses.translation] + [
        f"r{axes[i]}" for i in poses.rotation]
    np.savetxt(path, np.hstack([poses.readings, poses.values]), delimiter=",", header=",".join(header), comments="",
               fmt="%.12g")
    return path
