r"""A study's description: what is run, what varies, and the trials it expands to.

A study file (YAML) names a mechanism, a motion, the controllers to compare, a plant, a
duration, and the parameters that vary::

    name: my-study
    mechanism: aghili-slider        # a built-in or a robot folder
    motion: paper                   # "paper" (the paper's path and initial state) or "default"
    duration: 3.0                   # [s]
    rate: 1000.0                    # [Hz]
    plant: internal                 # or mujoco
    seed: 7
    draws: 20                       # Monte Carlo draws per scenario and grid point
    velocity: differentiate         # the drives' velocities: from the positions (default), or measured
    controllers:
      - {name: printed, law: paper}
      - {name: consistent, law: consistent, allocation: bounded}
      - {name: unprojected, law: consistent, form: unprojected}
    fixed: {torque_limit: 3.2}      # the same in every trial
    scenarios:                      # each trial belongs to one
      - {name: ideal, velocity: measured}
      - {name: friction, vary: {viscous: {uniform: [0.0, 0.02]}, coulomb: 0.01}}
    sweep: {kp: [200, 480], kd: [30, 45]}   # a grid: every combination, in every scenario

A value is a constant, ``{uniform: [lo, hi]}``, ``{normal: [mean, std]}``,
``{loguniform: [lo, hi]}`` or ``{choice: [a, b, ...]}``. :data:`PARAMETERS` lists what may vary.

Each trial's draws come from ``numpy.random.SeedSequence(seed, spawn_key=(scenario,
grid point, draw))``: the numbers do not depend on the order trials run in, nor on the
cluster, and every controller meets the same draws (a paired comparison).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InputError

PARAMETERS: dict[str, str] = {
    "mass_error": ("relative error of every body's mass and inertia in the controller's model (drawn per body "
                   "within +-value)"),
    "com_error": "offset of every body's centre of mass in the controller's model, within +-value per axis [m]",
    "geometry_error": ("relative error of every link length in the controller's model, within +-value (a built-in "
                       "mechanism whose parameters have links)"),
    "viscous": "the plant's viscous friction on every joint [N m s/rad]",
    "coulomb": "the plant's Coulomb friction on every joint [N m]",
    "armature": "the MuJoCo plant's joint armature, every joint [kg m^2] (plant: mujoco only)",
    "torque_constant_error": "relative error of each motor's torque constant (drawn per motor within +-value)",
    "torque_noise": "white noise on each applied motor torque, std [N m]",
    "encoder_bits": "encoder resolution, bits per turn (0: exact)",
    "encoder_noise": "white noise on each encoder reading, std [rad]",
    "velocity_filter_hz": "cutoff of the drive's velocity filter (velocities differentiated from positions) [Hz]",
    "delay": "whole control periods between a command and its application",
    "rate": "the control rate [Hz]",
    "torque_limit": "every motor's limit [N m] (the bounded allocation's, and a clip for the others)",
    "estimator_error": "the passive-joint estimator's initial error, std per joint [rad]",
    "kp": "the proportional gain (a scalar: K_P = kp 1)",
    "kd": "the derivative gain (a scalar: K_D = kd 1)",
}
"""What a study may vary, with its meaning and unit."""

INTEGER = ("encoder_bits", "delay")
DEFAULTS: dict[str, float] = {"mass_error": 0.0, "com_error": 0.0, "geometry_error": 0.0, "viscous": 0.0,
                              "coulomb": 0.0, "armature": 0.0,
                              "torque_constant_error": 0.0, "torque_noise": 0.0, "encoder_bits": 0,
                              "encoder_noise": 0.0, "velocity_filter_hz": 0.0, "delay": 0, "estimator_error": 0.0}
LAWS = ("paper", "consistent")
ALLOCATIONS = ("min-norm", "bounded")
FORMS = ("projected", "unprojected")


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of the comparison: a name, the law (18) "paper" or "consistent", the
    allocation, and the torque form ("projected", or the "unprojected" baseline)."""

    name: str
    law: str = "consistent"
    allocation: str = "min-norm"
    form: str = "projected"


@dataclass(frozen=True)
class Scenario:
    """A named set of varied parameters; ``velocity`` overrides the study's sensor model
    ("measured": a velocity sensor; "differentiate": velocities from the positions)."""

    name: str
    vary: dict[str, Any] = field(default_factory=dict)
    velocity: str | None = None


@dataclass(frozen=True)
class StudySpec:
    """A parsed and checked study (see the module docstring)."""

    name: str
    mechanism: str
    motion: str = "paper"
    duration: float = 3.0
    rate: float = 1000.0
    plant: str = "internal"
    seed: int = 0
    draws: int = 1
    velocity: str = "differentiate"
    controllers: tuple[ControllerSpec, ...] = ()
    scenarios: tuple[Scenario, ...] = (Scenario("nominal"),)
    fixed: dict[str, Any] = field(default_factory=dict)
    sweep: dict[str, list] = field(default_factory=dict)
    folder: str = "."

    def grid(self) -> list[dict[str, Any]]:
        """The sweep's points (every combination), or one empty point."""
        if not self.sweep:
            return [{}]
        names = list(self.sweep)
        return [dict(zip(names, values)) for values in itertools.product(*(self.sweep[n] for n in names))]

    def trials(self) -> list[dict[str, Any]]:
        """Every trial, in a fixed order: its id, scenario, grid point, draw, controller and the
        parameter values drawn for it."""
        out: list[dict[str, Any]] = []
        grid = self.grid()
        for si, scenario in enumerate(self.scenarios):
            for gi, point in enumerate(grid):
                for draw in range(self.draws):
                    rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(si, gi, draw)))
                    values = {**DEFAULTS, **{k: _draw(v, rng, k) for k, v in self.fixed.items()}}
                    values.update({k: _draw(v, rng, k) for k, v in scenario.vary.items()})
                    values.update(point)
                    plant_seed = int(rng.integers(2**31 - 1))
                    for controller in self.controllers:
                        out.append({"trial": len(out), "scenario": scenario.name, "grid": gi, "draw": draw,
                                    "controller": controller.name, "seed": plant_seed,
                                    "velocity": scenario.velocity or self.velocity, **values})
        return out


def _draw(value: Any, rng: np.random.Generator, name: str) -> Any:
    if isinstance(value, dict):
        if len(value) != 1:
            raise InputError(f"{name}: a distribution is one of uniform, normal, loguniform, choice, got {value}")
        (kind, args), = value.items()
        if kind == "choice":
            return args[int(rng.integers(len(args)))]
        lo, hi = (float(a) for a in args)
        x = {"uniform": lambda: rng.uniform(lo, hi), "normal": lambda: rng.normal(lo, hi),
             "loguniform": lambda: float(np.exp(rng.uniform(np.log(lo), np.log(hi))))}[kind]()
        return int(round(x)) if name in INTEGER else float(x)
    return value


def _check_value(where: str, name: str, value: Any) -> None:
    if name not in PARAMETERS:
        raise InputError(f"{where}: unknown parameter {name!r}; choose from {sorted(PARAMETERS)}")
    if isinstance(value, dict):
        if len(value) != 1 or next(iter(value)) not in ("uniform", "normal", "loguniform", "choice"):
            raise InputError(f"{where}.{name}: a distribution is {{uniform|normal|loguniform: [a, b]}} or "
                             f"{{choice: [...]}}, got {value!r}")
        (kind, args), = value.items()
        if not isinstance(args, list) or (kind != "choice" and (len(args) != 2 or not all(
                isinstance(a, (int, float)) and not isinstance(a, bool) for a in args))):
            raise InputError(f"{where}.{name}.{kind} needs a list {'of values' if kind == 'choice' else '[a, b]'}, "
                             f"got {args!r}")
        if kind == "loguniform" and min(args) <= 0:
            raise InputError(f"{where}.{name}.loguniform needs positive bounds, got {args}")
    elif not (isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)):
        raise InputError(f"{where}.{name} must be a number or a distribution, got {value!r}")


def parse(data: dict, folder: str | Path = ".", source: str = "study") -> StudySpec:
    """A :class:`StudySpec` from a parsed study file; ``folder`` resolves relative paths."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: a study is a mapping, got {type(data).__name__}")
    known = {"name", "mechanism", "motion", "duration", "rate", "plant", "seed", "draws", "velocity", "controllers",
             "scenarios", "fixed", "sweep", "description"}
    unknown = set(data) - known
    if unknown:
        raise InputError(f"{source}: unknown keys {sorted(unknown)}; a study has {sorted(known)}")
    if "mechanism" not in data:
        raise InputError(f"{source}: mechanism: is missing (a built-in name or a robot folder)")
    controllers = []
    for k, c in enumerate(data.get("controllers") or []):
        if not isinstance(c, dict) or "name" not in c:
            raise InputError(f"{source}: controllers[{k}] must be a mapping with a name, got {c!r}")
        extra = set(c) - {"name", "law", "allocation", "form"}
        if extra:
            raise InputError(f"{source}: controllers[{k}] has unknown keys {sorted(extra)}")
        spec = ControllerSpec(str(c["name"]), str(c.get("law", "consistent")), str(c.get("allocation", "min-norm")),
                              str(c.get("form", "projected")))
        for key, options in (("law", LAWS), ("allocation", ALLOCATIONS), ("form", FORMS)):
            if getattr(spec, key) not in options:
                raise InputError(f"{source}: controllers[{k}].{key} must be one of {options}, got "
                                 f"{getattr(spec, key)!r}")
        controllers.append(spec)
    if not controllers:
        raise InputError(f"{source}: controllers: name at least one controller")
    if len({c.name for c in controllers}) != len(controllers):
        raise InputError(f"{source}: controllers: two have the same name")
    scenarios = []
    for k, sc in enumerate(data.get("scenarios") or [{"name": "nominal"}]):
        if not isinstance(sc, dict) or "name" not in sc:
            raise InputError(f"{source}: scenarios[{k}] must be a mapping with a name, got {sc!r}")
        vary = sc.get("vary") or {}
        if not isinstance(vary, dict):
            raise InputError(f"{source}: scenarios[{k}].vary must be a mapping of parameters")
        extra = set(sc) - {"name", "vary", "velocity"}
        if extra:
            raise InputError(f"{source}: scenarios[{k}] has unknown keys {sorted(extra)} (name, vary, velocity)")
        for name, value in vary.items():
            _check_value(f"{source}: scenarios[{k}].vary", name, value)
        velocity = sc.get("velocity")
        if velocity not in (None, "measured", "differentiate"):
            raise InputError(f"{source}: scenarios[{k}].velocity must be measured or differentiate, got {velocity!r}")
        scenarios.append(Scenario(str(sc["name"]), dict(vary), velocity))
    fixed = data.get("fixed") or {}
    if not isinstance(fixed, dict):
        raise InputError(f"{source}: fixed must be a mapping of parameters")
    for name, value in fixed.items():
        _check_value(f"{source}: fixed", name, value)
    sweep = data.get("sweep") or {}
    if not isinstance(sweep, dict):
        raise InputError(f"{source}: sweep must be a mapping of parameter -> list of values")
    for name, values in sweep.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{source}: sweep.{name} must be a non-empty list of values")
        for v in values:
            _check_value(f"{source}: sweep", name, v)
    draws = data.get("draws", 1)
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise InputError(f"{source}: draws must be a positive integer, got {draws!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{source}: seed must be a non-negative integer, got {seed!r}")
    for key in ("duration", "rate"):
        v = data.get(key, 3.0 if key == "duration" else 1000.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise InputError(f"{source}: {key} must be a positive number, got {v!r}")
    if data.get("plant", "internal") not in ("internal", "mujoco"):
        raise InputError(f"{source}: plant must be internal or mujoco, got {data.get('plant')!r}")
    if data.get("motion", "paper") not in ("paper", "default"):
        raise InputError(f"{source}: motion must be paper or default, got {data.get('motion')!r}")
    if data.get("velocity", "differentiate") not in ("differentiate", "measured"):
        raise InputError(f"{source}: velocity must be differentiate or measured, got {data.get('velocity')!r}")
    return StudySpec(str(data.get("name", "study")), str(data["mechanism"]), str(data.get("motion", "paper")),
                     float(data.get("duration", 3.0)), float(data.get("rate", 1000.0)),
                     str(data.get("plant", "internal")),
                     int(seed), int(draws), str(data.get("velocity", "differentiate")), tuple(controllers),
                     tuple(scenarios), dict(fixed), dict(sweep), str(Path(folder).resolve()))


BUILTIN = {name: Path(__file__).with_name(f"{name}.yaml")
           for name in ("aghili-robustness", "aghili-robustness-mujoco", "aghili-gains")}
"""The studies that ship with projctl, by name."""


def load(name_or_path: str | Path) -> StudySpec:
    """A built-in study by name, or a study file."""
    import yaml

    from ...core import yamlfile

    path = BUILTIN.get(str(name_or_path), Path(name_or_path))
    if not path.is_file():
        raise InputError(f"no study {name_or_path!r}: give a study YAML file or one of {sorted(BUILTIN)}")
    try:
        data = yamlfile.parse(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not a readable YAML study ({yamlfile.message(exc)})") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable YAML study ({exc})") from exc
    return parse(data, path.parent, str(path))
