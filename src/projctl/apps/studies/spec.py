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

Each trial's draws come from ``numpy.random.SeedSequence(seed, spawn_key=(scenario_key(name),
grid point, draw))``, the scenario keyed by its name (:func:`scenario_key`): the numbers do
not depend on the order trials run in, nor on the cluster, nor on the other scenarios of the
file, and every controller meets the same draws (a paired comparison).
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
    "encoder_offset": ("each motor encoder's zero offset in the plant, drawn per motor within +-value [rad]; the "
                       "controller's model assumes none (an uncalibrated robot)"),
    "velocity_filter_hz": "cutoff of the drive's velocity filter (velocities differentiated from positions) [Hz]",
    "delay": "whole control periods between a command and its application",
    "rate": "the control rate [Hz]",
    "torque_limit": "every motor's limit [N m] (the bounded allocation's, and a clip for the others)",
    "estimator_error": "the passive-joint estimator's initial error, std per joint [rad]",
    "estimator_rate": "the passive-joint estimator's convergence rate, its default gain's [1/s] (default 200)",
    "kp": "the proportional gain (a scalar: K_P = kp 1)",
    "kd": "the derivative gain (a scalar: K_D = kd 1)",
}
"""What a study may vary, with its meaning and unit."""

INTEGER = ("encoder_bits", "delay")
_INF = float("inf")
DOMAINS: dict[str, tuple[float, float, bool]] = {
    "mass_error": (0.0, 1.0, True), "com_error": (0.0, _INF, True), "geometry_error": (0.0, 1.0, True),
    "viscous": (0.0, _INF, True), "coulomb": (0.0, _INF, True), "armature": (0.0, _INF, True),
    "torque_constant_error": (0.0, 1.0, True), "torque_noise": (0.0, _INF, True),
    "encoder_bits": (0.0, 64.0, True), "encoder_noise": (0.0, _INF, True), "encoder_offset": (0.0, _INF, True), "velocity_filter_hz": (0.0, _INF, True),
    "delay": (0.0, 1000.0, True), "rate": (0.0, _INF, False), "torque_limit": (0.0, _INF, False),
    "estimator_error": (0.0, _INF, True), "estimator_rate": (0.0, _INF, False), "kp": (0.0, _INF, False),
    "kd": (0.0, _INF, False),
}
"""Each parameter's domain (low, high, whether low is included; high is included when
finite and closed, as for encoder_bits <= 64): a relative error below 1 (a mass or a torque
constant of the wrong sign is no error), friction, noise and delays >= 0, rates, limits and
gains > 0. Every constant, every distribution's bounds and every draw is checked against it."""


def _in_domain(name: str, x: float) -> bool:
    lo, hi, closed = DOMAINS[name]
    above = x >= lo if closed else x > lo
    below = x <= hi if name in INTEGER else x < hi if hi < _INF else True
    return bool(np.isfinite(x) and above and below)


def _domain_text(name: str) -> str:
    lo, hi, closed = DOMAINS[name]
    left = "[" if closed else "("
    right = "]" if name in INTEGER else ")"
    kind = "an integer in " if name in INTEGER else ""
    return f"{kind}{left}{lo:g}, {hi:g}{right}"
DEFAULTS: dict[str, float] = {"mass_error": 0.0, "com_error": 0.0, "geometry_error": 0.0, "viscous": 0.0,
                              "coulomb": 0.0, "armature": 0.0,
                              "torque_constant_error": 0.0, "torque_noise": 0.0, "encoder_bits": 0,
                              "encoder_noise": 0.0, "encoder_offset": 0.0, "velocity_filter_hz": 0.0, "delay": 0,
                              "estimator_error": 0.0}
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
        outside: dict[tuple[str, str], list[float]] = {}  # the draws outside their domain
        counts: dict[tuple[str, str], int] = {}  # and all the draws, per place and parameter
        grid = self.grid()
        for si, scenario in enumerate(self.scenarios):
            key = scenario_key(scenario.name)
            for gi, point in enumerate(grid):
                for draw in range(self.draws):
                    rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(key, gi, draw)))
                    values = dict(DEFAULTS)
                    # the fixed values first, then the scenario's (the order of the draws)
                    for where, given in (("fixed", self.fixed), (f"scenarios[{si}].vary", scenario.vary)):
                        for k, v in given.items():
                            values[k] = _draw(v, rng, k)
                            if isinstance(v, dict):
                                counts[where, k] = counts.get((where, k), 0) + 1
                                if not _in_domain(k, float(values[k])):
                                    outside.setdefault((where, k), []).append(float(values[k]))
                    values.update(point)
                    # one type a column: integers for the integer parameters, floats for the rest
                    values = {k: (int(v) if k in INTEGER else float(v)) if k in DOMAINS and
                              isinstance(v, (int, float)) and not isinstance(v, bool) else v for k, v in values.items()}
                    plant_seed = int(rng.integers(2**31 - 1))
                    for controller in self.controllers:
                        out.append({"trial": len(out), "scenario": scenario.name, "grid": gi, "draw": draw,
                                    "controller": controller.name, "seed": plant_seed,
                                    "velocity": scenario.velocity or self.velocity, **values})
        if outside:  # never dropped: refused, before anything runs
            lines = [f"{where}.{k}: {len(v)} of {counts[where, k]} draws lie outside its domain {_domain_text(k)} "
                     f"(e.g. {v[0]:.4g}); narrow the distribution or use uniform"
                     for (where, k), v in sorted(outside.items())]
            raise InputError(f"study {self.name!r}: {len(lines)} error{'s' if len(lines) > 1 else ''}:\n"
                             + "\n".join(f"  {line}" for line in lines))
        return out


def scenario_key(name: str) -> int:
    """A scenario's part of its trials' seeds: from its name (the first 8 bytes of its SHA-256),
    not its place in the file, so that adding or moving a scenario leaves the others' draws."""
    import hashlib

    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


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


def _check_value(where: str, name: str, value: Any, errors: list[str]) -> None:
    """Check a constant or a distribution of parameter ``name`` against its domain; append one
    line per problem to ``errors``."""
    if name not in PARAMETERS:
        errors.append(f"{where}: unknown parameter {name!r}; choose from {sorted(PARAMETERS)}")
        return
    domain = _domain_text(name)

    def number(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool) and bool(np.isfinite(x))

    if isinstance(value, dict):
        if len(value) != 1 or next(iter(value)) not in ("uniform", "normal", "loguniform", "choice"):
            errors.append(f"{where}.{name}: a distribution is {{uniform|normal|loguniform: [a, b]}} or "
                          f"{{choice: [...]}}, got {value!r}")
            return
        (kind, args), = value.items()
        if not isinstance(args, list) or (kind != "choice" and (len(args) != 2 or not all(number(a) for a in args))):
            errors.append(f"{where}.{name}.{kind} needs a list {'of values' if kind == 'choice' else '[a, b]'} of "
                          f"finite numbers, got {args!r}")
            return
        if kind == "choice":
            if not args:
                errors.append(f"{where}.{name}.choice needs at least one value")
            for v in args:
                _check_value(f"{where}.{name}.choice", name, v, errors)
        elif kind == "normal":
            if not args[1] > 0:
                errors.append(f"{where}.{name}.normal: the standard deviation must be > 0, got {args[1]!r}")
            if not _in_domain(name, float(args[0])):
                errors.append(f"{where}.{name}.normal: the mean {args[0]!r} lies outside {name}'s domain {domain}")
        else:
            lo, hi = (float(x) for x in args)
            if not lo <= hi:
                errors.append(f"{where}.{name}.{kind}: the bounds [{args[0]!r}, {args[1]!r}] are reversed: give "
                              "[low, high]")
            if kind == "loguniform" and not lo > 0:
                errors.append(f"{where}.{name}.loguniform needs positive bounds, got {args}")
            for x in (lo, hi):
                if not _in_domain(name, x):
                    errors.append(f"{where}.{name}.{kind}: the bound {x:g} lies outside {name}'s domain {domain}")
    elif not number(value):
        errors.append(f"{where}.{name} must be a finite number or a distribution, got {value!r}")
    elif name in INTEGER and float(value) != int(value):
        errors.append(f"{where}.{name} must be an integer, got {value!r}")
    elif not _in_domain(name, float(value)):
        errors.append(f"{where}.{name} = {value!r} lies outside its domain {domain}")


def parse(data: dict, folder: str | Path = ".", source: str = "study") -> StudySpec:
    """A :class:`StudySpec` from a parsed study file; ``folder`` resolves relative paths.

    Every key, value and distribution is checked before anything runs, against the domain of
    its parameter (:data:`DOMAINS`); so are the draws the trials will take (none is dropped
    later). Raises one :class:`InputError` whose lines name every problem found."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: a study is a mapping, got {type(data).__name__}")
    errors: list[str] = []
    known = {"name", "mechanism", "motion", "duration", "rate", "plant", "seed", "draws", "velocity", "controllers",
             "scenarios", "fixed", "sweep", "description"}
    unknown = set(map(str, data)) - known
    if unknown:
        errors.append(f"unknown keys {sorted(unknown)}; a study has {sorted(known)}")
    if not isinstance(data.get("name", "study"), str) or not str(data.get("name", "study")).strip():
        errors.append(f"name must be a text, the study's name, got {data.get('name')!r}")
    mechanism = data.get("mechanism")
    if mechanism is not None and not isinstance(mechanism, str):
        errors.append(f"mechanism must be a text (a built-in name or a robot folder), got {mechanism!r}")
        mechanism = None
    elif mechanism is None:
        errors.append("mechanism: is missing (a built-in name or a robot folder)")
    else:
        problem = _mechanism_problem(str(mechanism), Path(folder))
        if problem:
            errors.append(problem)
    controllers = []
    entries = data.get("controllers") or []
    if not isinstance(entries, list):
        errors.append(f"controllers must be a list of mappings, got {entries!r}")
        entries = []
    for k, c in enumerate(entries):
        if not isinstance(c, dict) or "name" not in c:
            errors.append(f"controllers[{k}] must be a mapping with a name, got {c!r}")
            continue
        extra = set(c) - {"name", "law", "allocation", "form"}
        if extra:
            errors.append(f"controllers[{k}] has unknown keys {sorted(extra)} (name, law, allocation, form)")
        spec = ControllerSpec(str(c["name"]), str(c.get("law", "consistent")), str(c.get("allocation", "min-norm")),
                              str(c.get("form", "projected")))
        for key, options in (("law", LAWS), ("allocation", ALLOCATIONS), ("form", FORMS)):
            if getattr(spec, key) not in options:
                errors.append(f"controllers[{k}].{key} must be one of {options}, got {getattr(spec, key)!r}")
        controllers.append(spec)
    if not controllers and not any(e.startswith("controllers") for e in errors):
        errors.append("controllers: name at least one controller")
    names = [c.name for c in controllers]
    for name in sorted({n for n in names if names.count(n) > 1}):
        errors.append(f"controllers: two are named {name!r}; give each its own name")
    fixed = data.get("fixed") or {}
    if not isinstance(fixed, dict):
        errors.append("fixed must be a mapping of parameters")
        fixed = {}
    for name, value in fixed.items():
        _check_value("fixed", str(name), value, errors)
    sweep = data.get("sweep") or {}
    if not isinstance(sweep, dict):
        errors.append("sweep must be a mapping of parameter -> list of values")
        sweep = {}
    for name, values in sweep.items():
        if not isinstance(values, list) or not values:
            errors.append(f"sweep.{name} must be a non-empty list of values")
            continue
        for v in values:
            _check_value("sweep", str(name), v, errors)
        if name in fixed:
            errors.append(f"sweep.{name}: {name!r} is also in fixed; keep one")
    scenarios = []
    entries = data.get("scenarios") or [{"name": "nominal"}]
    if not isinstance(entries, list):
        errors.append(f"scenarios must be a list of mappings, got {entries!r}")
        entries = []
    for k, sc in enumerate(entries):
        if not isinstance(sc, dict) or "name" not in sc:
            errors.append(f"scenarios[{k}] must be a mapping with a name, got {sc!r}")
            continue
        vary = sc.get("vary") or {}
        if not isinstance(vary, dict):
            errors.append(f"scenarios[{k}].vary must be a mapping of parameters")
            vary = {}
        extra = set(sc) - {"name", "vary", "velocity"}
        if extra:
            errors.append(f"scenarios[{k}] has unknown keys {sorted(extra)} (name, vary, velocity)")
        for name, value in vary.items():
            _check_value(f"scenarios[{k}].vary", str(name), value, errors)
            if name in sweep:
                errors.append(f"scenarios[{k}].vary.{name}: {name!r} is also swept; keep one")
        velocity = sc.get("velocity")
        if velocity not in (None, "measured", "differentiate"):
            errors.append(f"scenarios[{k}].velocity must be measured or differentiate, got {velocity!r}")
        scenarios.append(Scenario(str(sc["name"]), dict(vary), velocity))
    names = [s.name for s in scenarios]
    for name in sorted({n for n in names if names.count(n) > 1}):
        errors.append(f"scenarios: two are named {name!r}; give each its own name (their trials would merge)")
    draws = data.get("draws", 1)
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        errors.append(f"draws must be a positive integer, got {draws!r}")
        draws = 1
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        errors.append(f"seed must be a non-negative integer, got {seed!r}")
        seed = 0
    timing = {}
    for key, default in (("duration", 3.0), ("rate", 1000.0)):
        v = data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and np.isfinite(v)):
            errors.append(f"{key} must be a finite positive number [{'s' if key == 'duration' else 'Hz'}], got {v!r}")
            v = default
        timing[key] = float(v)
    if timing["duration"] * timing["rate"] < 1.0:
        errors.append(f"duration {timing['duration']:g} s is shorter than one control period at {timing['rate']:g} Hz")
    for key, options, default in (("plant", ("internal", "mujoco"), "internal"), ("motion", ("paper", "default"), "paper"),
                                  ("velocity", ("differentiate", "measured"), "differentiate")):
        if data.get(key, default) not in options:
            errors.append(f"{key} must be {' or '.join(options)}, got {data.get(key)!r}")
    if errors:
        raise InputError(f"{source}: {len(errors)} error{'s' if len(errors) > 1 else ''}:\n"
                         + "\n".join(f"  {e}" for e in errors))
    spec = StudySpec(str(data.get("name", "study")), str(mechanism), str(data.get("motion", "paper")),
                     timing["duration"], timing["rate"], str(data.get("plant", "internal")),
                     int(seed), int(draws), str(data.get("velocity", "differentiate")), tuple(controllers),
                     tuple(scenarios), dict(fixed), dict(sweep), str(Path(folder).resolve()))
    spec.trials()  # every draw within its domain, or the InputError that names them
    return spec


def from_record(folder: str | Path) -> StudySpec:
    """The spec a study folder's ``study.json`` records (what ``run_study`` wrote), parsed and
    checked again: ``projctl study report`` and ``rerun`` work from the folder alone."""
    import json

    path = Path(folder) / "study.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{folder} holds no study.json: name a folder written by projctl study") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path} is not readable JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise InputError(f"{path} must hold the study's spec (a JSON object), got a {type(data).__name__}")
    home = data.pop("folder", ".")
    for key in ("trials", "written", "spec_hash"):  # the record's bookkeeping, not the spec
        data.pop(key, None)
    data["scenarios"] = [{k: v for k, v in sc.items() if v is not None} for sc in data.get("scenarios") or []]
    return parse(data, home, str(path))


def _mechanism_problem(mechanism: str, folder: Path) -> str | None:
    """Why ``mechanism`` names neither a built-in nor a robot folder (None when it does)."""
    from ... import mechanisms

    if mechanism in mechanisms.names():
        return None
    path = Path(mechanism)
    path = path if path.is_absolute() else folder / path
    target = path if path.suffix in (".yaml", ".yml") else path / "robot.yaml"
    if target.is_file():
        return None
    return (f"mechanism: {mechanism!r} is neither a built-in ({', '.join(mechanisms.names())}) nor a robot folder "
            f"(no {target})")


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
