r"""What a study's table says: ``summary.json`` and its figures.

* ``summary.json``: for each scenario and controller, the trials, their statuses, and the
  tracking error's median with its 90 % bootstrap interval, its 90th percentile and maximum
  [m]; for each scenario, each controller's paired ratio to the first controller (the same
  plant draws: the ratio per draw, its median with an interval, and its wins in k of n);
  each scenario's effect (its median error over the first scenario's, the baseline); within
  each scenario, the sensitivity of the error to each parameter drawn there (Spearman's rank
  correlation); the global sensitivity to every drawn factor (``global_sensitivity``: rank
  regression coefficients with intervals, and their R^2); and the warnings of intervals that
  rest on too few draws (:mod:`.statistics`).
* ``errors.png``: the median error per scenario and controller, in mm on a log axis with a
  1 mm line, with its interval; below, each controller's paired ratio to the first with its
  interval, its value written over it ("Which controller tracks better, under each
  condition, and by how much?").
* ``sensitivity.png``: a tornado chart of the scenarios' effects ("Which condition moves each
  controller's error most?") and, beside it, the global sensitivity in the scenario that draws
  the most factors: the standardized rank regression coefficients of the error on every drawn
  factor at once (each body's mass factor, each offset, each drawn parameter), the ten largest,
  with their 90 % intervals ("which drawn factor moves the error most?").
* ``summary.json``'s ``grid``, for a sweep: each grid point's median error with its interval,
  per scenario and controller (the scenario's own median pools the grid).
* ``sweep.png``, for a sweep of two parameters: heat maps of the median error and of the peak
  torque over the grid, the points whose trials all keep the error under ``ERROR_BOUND``
  and never clip marked ("Which gains keep the error under 1 mm?").
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...simulation.storage import write_atomic, write_text_atomic  # noqa: E402
from ..experiments.figures import save_figure  # noqa: E402
from .spec import PARAMETERS, StudySpec  # noqa: E402
from .statistics import LEVEL, median_interval, paired_ratio, precision_warning, rank_regression  # noqa: E402

ERROR_BOUND = 1e-3
"""The tracking error [m] a sweep's feasible region keeps under."""
ERROR = "tracking_error_max_m"


def _columns(table) -> dict[str, np.ndarray]:
    return {name: np.asarray(table.column(name).to_pylist(), dtype=object) for name in table.column_names}


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import spearmanr

    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return 0.0
    return float(spearmanr(x[ok], y[ok]).statistic)


def summarize(spec: StudySpec, table) -> dict:
    """The summary of a study's table (see the module docstring)."""
    c = _columns(table)
    err = np.array([np.nan if v is None else float(v) for v in c.get(ERROR, np.full(table.num_rows, np.nan))])
    out: dict = {"study": spec.name, "trials": int(table.num_rows), "error_metric": ERROR, "level": LEVEL,
                 "scenarios": {}, "ratios": {}, "effects": {}, "sensitivity": {}, "global_sensitivity": {},
                "warnings": []}
    usable = np.isfinite(err) & (c["status"] != "diverged") & (c["status"] != "failed")
    for scenario in spec.scenarios:
        entry = {}
        for ctrl in spec.controllers:
            m = (c["scenario"] == scenario.name) & (c["controller"] == ctrl.name)
            statuses = {str(k): int(v) for k, v in zip(*np.unique(c["status"][m].astype(str), return_counts=True))}
            finite = err[m & usable]
            interval = median_interval(finite)
            entry[ctrl.name] = {
                "trials": int(m.sum()), "statuses": statuses,
                "error_median_m": float(np.median(finite)) if finite.size else None,
                "error_interval_m": interval.as_dict() if finite.size else None,
                "error_p90_m": float(np.percentile(finite, 90)) if finite.size else None,
                "error_max_m": float(np.max(finite)) if finite.size else None,
            }
            warning = precision_warning(interval, f"{scenario.name}/{ctrl.name} median error")
            if warning:
                out["warnings"].append(warning)
        out["scenarios"][scenario.name] = entry
        # Paired: the same (grid point, draw) met by each controller and by the first.
        ref = spec.controllers[0].name
        pairs = {}
        for ctrl in spec.controllers[1:]:
            a, b = _paired(c, err, usable, scenario.name, ctrl.name, ref)
            ratio = paired_ratio(a, b)
            pairs[ctrl.name] = {"reference": ref, **ratio.as_dict()}
        out["ratios"][scenario.name] = pairs
        if spec.sweep:  # a sweep: each grid point apart, since a scenario's median pools them
            points = []
            for gi, point in enumerate(spec.grid()):
                entry = {"point": point}
                for ctrl in spec.controllers:
                    m = (c["scenario"] == scenario.name) & (c["controller"] == ctrl.name) & (c["grid"] == gi)
                    iv = median_interval(err[m & usable])
                    entry[ctrl.name] = {"trials": int(m.sum()), "usable": int((m & usable).sum()),
                                        "error_interval_m": iv.as_dict() if iv.n else None}
                points.append(entry)
            out.setdefault("grid", {})[scenario.name] = points
    base = spec.scenarios[0].name
    for ctrl in spec.controllers:
        # Each scenario's effect: its median error over the first scenario's (the baseline).
        b = out["scenarios"][base][ctrl.name]["error_median_m"]
        out["effects"][ctrl.name] = {
            sc.name: (out["scenarios"][sc.name][ctrl.name]["error_median_m"] / b
                      if b and out["scenarios"][sc.name][ctrl.name]["error_median_m"] is not None else None)
            for sc in spec.scenarios[1:]}
        # Within a scenario, how the error ranks with each parameter drawn there.
        sens: dict = {}
        for sc in spec.scenarios:
            m = (c["controller"] == ctrl.name) & (c["scenario"] == sc.name)
            drawn = [p for p, v in sc.vary.items() if isinstance(v, dict)] + list(spec.sweep)
            if drawn:
                sens[sc.name] = {p: _spearman(np.array([float(v) for v in c[p][m]]), err[m]) for p in drawn if p in c}
        out["sensitivity"][ctrl.name] = sens
        # Every drawn factor at once: rank regression, with intervals.
        glob: dict = {}
        for sc in spec.scenarios:
            m = (c["controller"] == ctrl.name) & (c["scenario"] == sc.name) & usable
            factors = _factors(c, m, sc, spec)
            result = rank_regression(factors, err[m]) if factors else None
            if result is not None:
                glob[sc.name] = result.as_dict()
        out["global_sensitivity"][ctrl.name] = glob
    return out


def _factors(c: dict, m: np.ndarray, scenario, spec: StudySpec) -> dict[str, np.ndarray]:
    """Every factor drawn for the trials ``m``: the parameters drawn from distributions, and each
    element of the rows' per-body and per-motor draws (``mass_factor[2]``)."""
    from .trial import DRAWN

    out: dict[str, np.ndarray] = {}
    drawn = [p for p, v in {**spec.fixed, **scenario.vary}.items() if isinstance(v, dict)]
    for p in drawn:
        if p in c:
            out[p] = np.array([float(v) for v in c[p][m]])
    for key in DRAWN:
        if key not in c:
            continue
        lists = [v if isinstance(v, (list, tuple, np.ndarray)) else [] for v in c[key][m]]
        width = min((len(v) for v in lists), default=0)
        for i in range(width):
            out[f"{key}[{i}]"] = np.array([float(v[i]) for v in lists])
    return out


def _paired(c: dict, err: np.ndarray, usable: np.ndarray, scenario: str, ctrl: str, ref: str):
    """The errors of ``ctrl`` and ``ref`` on the same (grid point, draw) of ``scenario``, as
    two aligned arrays (NaN where a side is missing or unusable)."""
    def by_key(name: str) -> dict:
        m = (c["scenario"] == scenario) & (c["controller"] == name)
        return {(int(g), int(d)): (e if ok else np.nan) for g, d, e, ok in zip(c["grid"][m], c["draw"][m], err[m],
                                                                               usable[m])}

    mine, theirs = by_key(ctrl), by_key(ref)
    keys = sorted(set(mine) & set(theirs))
    return np.array([mine[k] for k in keys], dtype=float), np.array([theirs[k] for k in keys], dtype=float)


def _medians(spec: StudySpec, summary: dict, path: Path) -> Path:
    """Above: the median error [mm] per scenario and controller with its interval, on a log axis
    with a 1 mm line. Below: each controller's paired ratio to the first controller with its
    interval, the ratio written over each marker."""
    scenarios = [sc.name for sc in spec.scenarios]
    ctrls = [c.name for c in spec.controllers]
    width = min(14.0, max(6.4, 1.3 * len(scenarios) + 2.0))  # at most 1400 px at 100 dpi
    others = ctrls[1:]
    rows = 2 if others else 1
    fig, axes = plt.subplots(rows, 1, figsize=(width, 3.6 * rows + 0.6), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2] if others else [1]})
    ax = axes[0, 0]
    step = 0.8 / max(1, len(ctrls))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    def x_of(j: int, i: int) -> float:
        return j - 0.4 + step * (i + 0.5)

    for i, ctrl in enumerate(ctrls):
        xs, med, lo, hi = [], [], [], []
        for j, sc in enumerate(scenarios):
            iv = summary["scenarios"][sc][ctrl]["error_interval_m"]
            if iv and iv["median"] > 0:
                xs.append(x_of(j, i))
                med.append(iv["median"] * 1e3)
                lo.append(max(iv["median"] - iv["low"], 0.0) * 1e3)
                hi.append(max(iv["high"] - iv["median"], 0.0) * 1e3)
        ax.errorbar(xs, med, yerr=[lo, hi], fmt="o", capsize=4, label=ctrl, color=colours[i % len(colours)])
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="1 mm")
    ax.set_yscale("log")
    ax.set_ylabel("median max tracking error [mm]", fontsize=10)
    ax.legend(fontsize=10, ncol=min(5, len(ctrls) + 1))
    ax.set_title(f"{spec.name}: which controller tracks better, and by how much? ({summary['level']:.0%} intervals)",
                 fontsize=11)
    if others:
        ax = axes[1, 0]
        for i, ctrl in enumerate(others, start=1):
            for j, sc in enumerate(scenarios):
                r = summary["ratios"][sc].get(ctrl)
                if not r or not r["n"]:
                    continue
                q = r["ratio"]
                x = x_of(j, i)
                ax.errorbar([x], [q["median"]], yerr=[[q["median"] - q["low"]], [q["high"] - q["median"]]], fmt="s",
                            capsize=3, color=colours[i % len(colours)])
                ax.annotate(f"{q['median']:.2g}x", (x, q["high"]), textcoords="offset points", xytext=(0, 4),
                            ha="center", va="bottom", rotation=90, fontsize=10)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_yscale("log")
        ax.margins(y=0.35)
        ax.set_ylabel(f"paired ratio to {ctrls[0]}", fontsize=10)
    axes[-1, 0].set_xticks(range(len(scenarios)), scenarios, fontsize=10, rotation=20 if len(scenarios) > 4 else 0)
    for a in axes[:, 0]:
        a.tick_params(labelsize=10)
    return save_figure(fig, path, dpi=100)


def _tornado(spec: StudySpec, summary: dict, path: Path) -> Path | None:
    """Left: each scenario's effect on the median error (against the first scenario). Right: the
    global sensitivity in the scenario that draws the most factors, the ten largest rank
    regression coefficients with their intervals, per controller."""
    effects = summary["effects"]
    names = [sc.name for sc in spec.scenarios[1:]]
    glob = summary.get("global_sensitivity", {})
    counts = {sc.name: max((len(glob.get(ctrl, {}).get(sc.name, {}).get("factors", {})) for ctrl in glob), default=0)
              for sc in spec.scenarios}
    drawn = max(counts, key=counts.get) if counts and max(counts.values()) else None
    top: list[str] = []
    if drawn is not None:
        size: dict[str, float] = {}
        for ctrl in glob:
            for k, v in glob[ctrl].get(drawn, {}).get("factors", {}).items():
                size[k] = max(size.get(k, 0.0), abs(v["median"]))
        top = sorted(size, key=lambda k: -size[k])[:10]
    if not names and not top:
        return None
    panels = int(bool(names)) + int(bool(top))
    fig, axes = plt.subplots(1, panels, figsize=(min(14.0, 6.8 * panels), 0.45 * max(len(names), len(top), 2) + 1.8),
                             squeeze=False)
    height = 0.8 / max(1, len(effects))
    col = 0
    if names:
        ax = axes[0, col]
        order = sorted(names, key=lambda n: -max(abs(np.log10(d[n])) if d.get(n) else 0.0 for d in effects.values()))
        for i, (ctrl, d) in enumerate(effects.items()):
            ax.barh(np.arange(len(order)) + i * height, [np.log10(d[n]) if d.get(n) else 0.0 for n in order],
                    height=height, label=ctrl)
        ax.set_yticks(np.arange(len(order)) + 0.4 - height / 2, order, fontsize=10)
        ax.invert_yaxis()
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel(f"log10 (median max error / the {spec.scenarios[0].name} scenario's)", fontsize=10)
        ax.set_title("Which condition moves each controller's error most?", fontsize=10)
        ax.legend(fontsize=10)
        col += 1
    if top:
        ax = axes[0, col]
        for i, ctrl in enumerate(effects):
            factors = glob.get(ctrl, {}).get(drawn, {}).get("factors", {})
            mid = np.array([factors[k]["median"] if k in factors else np.nan for k in top])
            lo = np.array([factors[k]["low"] if k in factors else np.nan for k in top])
            hi = np.array([factors[k]["high"] if k in factors else np.nan for k in top])
            r2 = glob.get(ctrl, {}).get(drawn, {}).get("r2", float("nan"))
            ax.barh(np.arange(len(top)) + i * height, mid, height=height, xerr=[mid - lo, hi - mid],
                    label=f"{ctrl} (R² {r2:.2f})", capsize=2)
        ax.set_yticks(np.arange(len(top)) + 0.4 - height / 2, top, fontsize=10)
        ax.invert_yaxis()
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel(f"rank regression coefficient on the max tracking error ({summary['level']:.0%} intervals)",
                      fontsize=10)
        ax.set_title(f"Within '{drawn}': which drawn factor moves the error most?", fontsize=10)
        ax.legend(fontsize=10, loc="best")
    return save_figure(fig, path, dpi=100)


def _sweep(spec: StudySpec, table, path: Path) -> Path | None:
    if len(spec.sweep) != 2:
        return None
    (pa, va), (pb, vb) = spec.sweep.items()
    c = _columns(table)
    err = np.array([np.nan if v is None else float(v) for v in c[ERROR]])
    peak = np.array([np.nan if v is None else float(v) for v in c.get("effort_peak_max", np.full(len(err), None))])
    fig, axes = plt.subplots(len(spec.controllers), 2, figsize=(11, 3.8 * len(spec.controllers)), squeeze=False)
    for row, ctrl in enumerate(spec.controllers):
        E = np.full((len(vb), len(va)), np.nan)
        T = np.full_like(E, np.nan)
        feasible = np.zeros_like(E, dtype=bool)
        for i, a in enumerate(va):
            for j, b in enumerate(vb):
                m = (c["controller"] == ctrl.name) & (c[pa] == a) & (c[pb] == b)
                if m.any():
                    E[j, i] = np.nanmedian(err[m])
                    T[j, i] = np.nanmax(peak[m]) if np.isfinite(peak[m]).any() else np.nan
                    feasible[j, i] = bool(np.all(err[m] < ERROR_BOUND) and np.all(c["status"][m] == "ok"))
        for col, (Z, label) in enumerate(((np.log10(E), "log10 median max error [m]"), (T, "peak torque [N m]"))):
            ax = axes[row, col]
            im = ax.imshow(Z, origin="lower", aspect="auto")
            fig.colorbar(im, ax=ax, label=label)
            ax.set_xticks(range(len(va)), [f"{v:g}" for v in va], fontsize=10)
            ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb], fontsize=10)
            ax.set_xlabel(pa, fontsize=10)
            ax.set_ylabel(pb, fontsize=10)
            ys, xs = np.nonzero(feasible)
            ax.scatter(xs, ys, marker="o", facecolors="none", edgecolors="w", s=60)
            ax.set_title(f"{ctrl.name}: {label.split(' [')[0]}", fontsize=10)
    fig.suptitle(f"Which {pa}, {pb} keep the error under {ERROR_BOUND * 1e3:g} mm without clipping (circled)?",
                 fontsize=10)
    return save_figure(fig, path, dpi=100)


def write_report(spec: StudySpec, out: str | Path, csv: bool = False) -> dict:
    """Write ``summary.json``, the figures and (``csv``) ``trials.csv`` of a study in ``out``."""
    from .runner import read_table

    out = Path(out)
    table = read_table(out)
    summary = summarize(spec, table)
    summary["parameters"] = {p: PARAMETERS[p] for p in sorted({p for sc in spec.scenarios for p in sc.vary}
                                                                | set(spec.sweep) | set(spec.fixed))}
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2))
    _medians(spec, summary, out / "errors.png")
    _tornado(spec, summary, out / "sensitivity.png")
    _sweep(spec, table, out / "sweep.png")
    if csv:
        import pyarrow as pa
        import pyarrow.csv as pcsv

        # CSV has no lists: a list column (a row's per-body draws) goes as its JSON text
        flat = table
        for i, field in enumerate(table.schema):
            if pa.types.is_list(field.type) or pa.types.is_large_list(field.type):
                text = pa.array([json.dumps(v) for v in table.column(i).to_pylist()], pa.string())
                flat = flat.set_column(i, field.name, text)
        write_atomic(out / "trials.csv", lambda tmp: pcsv.write_csv(flat, tmp))
    return summary
