r"""What a study's table says: ``summary.json`` and its figures.

* ``summary.json``: for each scenario and controller, the trials, their statuses, and the
  tracking error's median, 90th percentile and maximum [m]; each scenario's effect (its
  median error over the first scenario's, the baseline); and, within each scenario, the
  sensitivity of the error to each parameter drawn there (Spearman's rank correlation).
* ``errors.png``: the distribution of the tracking error per controller, one panel per
  scenario ("How does each controller's error spread under each condition?").
* ``sensitivity.png``: a tornado chart of the scenarios' effects ("Which condition moves each
  controller's error most?") and, beside it, the rank correlations of the error with the
  parameters drawn in the scenario that draws the most ("which drawn parameter moves the error
  most?").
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
    out: dict = {"study": spec.name, "trials": int(table.num_rows), "error_metric": ERROR, "scenarios": {},
                 "effects": {}, "sensitivity": {}}
    for scenario in spec.scenarios:
        entry = {}
        for ctrl in spec.controllers:
            m = (c["scenario"] == scenario.name) & (c["controller"] == ctrl.name)
            e = err[m]
            statuses = {str(k): int(v) for k, v in zip(*np.unique(c["status"][m].astype(str), return_counts=True))}
            finite = e[np.isfinite(e) & (c["status"][m] != "diverged")]
            entry[ctrl.name] = {
                "trials": int(m.sum()), "statuses": statuses,
                "error_median_m": float(np.median(finite)) if finite.size else None,
                "error_p90_m": float(np.percentile(finite, 90)) if finite.size else None,
                "error_max_m": float(np.max(finite)) if finite.size else None,
            }
        out["scenarios"][scenario.name] = entry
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
    return out


def _violins(spec: StudySpec, table, path: Path) -> Path:
    c = _columns(table)
    err = np.array([np.nan if v is None else float(v) for v in c[ERROR]]) if ERROR in c else np.full(table.num_rows,
                                                                                                    np.nan)
    k = len(spec.scenarios)
    fig, axes = plt.subplots(1, k, figsize=(max(4.0, 2.6 * k), 3.6), sharey=True, squeeze=False)
    for ax, scenario in zip(axes[0], spec.scenarios):
        data, labels = [], []
        for ctrl in spec.controllers:
            m = (c["scenario"] == scenario.name) & (c["controller"] == ctrl.name) & np.isfinite(err) & (err > 0)
            data.append(np.log10(err[m]) if m.any() else np.array([np.nan]))
            labels.append(ctrl.name)
        good = [i for i, d in enumerate(data) if np.isfinite(d).any()]
        if good:
            ax.violinplot([data[i] for i in good], positions=[i + 1 for i in good], showmedians=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, fontsize=8)
        ax.set_title(scenario.name, fontsize=9)
    axes[0, 0].set_ylabel("log10 max tracking error [m]")
    fig.suptitle(f"{spec.name}: how does each controller's error spread under each condition?", fontsize=10)
    return save_figure(fig, path, dpi=100)


def _tornado(spec: StudySpec, summary: dict, path: Path) -> Path | None:
    """Left: each scenario's effect on the median error (against the first scenario). Right,
    where a scenario draws parameters: the rank correlation of the error with each of them in
    the scenario that draws the most."""
    effects = summary["effects"]
    names = [sc.name for sc in spec.scenarios[1:]]
    drawn = max(spec.scenarios, key=lambda sc: sum(isinstance(v, dict) for v in sc.vary.values()))
    params = [p for p, v in drawn.vary.items() if isinstance(v, dict)]
    if not names and not params:
        return None
    panels = int(bool(names)) + int(bool(params))
    fig, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 0.5 * max(len(names), len(params), 2) + 1.6),
                             squeeze=False)
    height = 0.8 / max(1, len(effects))
    col = 0
    if names:
        ax = axes[0, col]
        order = sorted(names, key=lambda n: -max(abs(np.log10(d[n])) if d.get(n) else 0.0 for d in effects.values()))
        for i, (ctrl, d) in enumerate(effects.items()):
            ax.barh(np.arange(len(order)) + i * height, [np.log10(d[n]) if d.get(n) else 0.0 for n in order],
                    height=height, label=ctrl)
        ax.set_yticks(np.arange(len(order)) + 0.4 - height / 2, order, fontsize=8)
        ax.invert_yaxis()
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel(f"log10 (median max error / the {spec.scenarios[0].name} scenario's)")
        ax.set_title("Which condition moves each controller's error most?", fontsize=10)
        ax.legend(fontsize=8)
        col += 1
    if params:
        ax = axes[0, col]
        sens = summary["sensitivity"]
        for i, ctrl in enumerate(effects):
            values = [sens.get(ctrl, {}).get(drawn.name, {}).get(p, 0.0) for p in params]
            ax.barh(np.arange(len(params)) + i * height, values, height=height, label=ctrl)
        ax.set_yticks(np.arange(len(params)) + 0.4 - height / 2, params, fontsize=8)
        ax.invert_yaxis()
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlim(-1, 1)
        ax.set_xlabel("Spearman rank correlation with the max tracking error")
        ax.set_title(f"Within '{drawn.name}': which drawn parameter moves the error most?", fontsize=10)
    return save_figure(fig, path, dpi=100)


def _sweep(spec: StudySpec, table, path: Path) -> Path | None:
    if len(spec.sweep) != 2:
        return None
    (pa, va), (pb, vb) = spec.sweep.items()
    c = _columns(table)
    err = np.array([np.nan if v is None else float(v) for v in c[ERROR]])
    peak = np.array([np.nan if v is None else float(v) for v in c.get("torque_peak_Nm_max", np.full(len(err), None))])
    fig, axes = plt.subplots(len(spec.controllers), 2, figsize=(8, 3.0 * len(spec.controllers)), squeeze=False)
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
            ax.set_xticks(range(len(va)), [str(v) for v in va], fontsize=7)
            ax.set_yticks(range(len(vb)), [str(v) for v in vb], fontsize=7)
            ax.set_xlabel(pa)
            ax.set_ylabel(pb)
            ys, xs = np.nonzero(feasible)
            ax.scatter(xs, ys, marker="o", facecolors="none", edgecolors="w", s=60)
            ax.set_title(f"{ctrl.name}: {label.split(' [')[0]}", fontsize=9)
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
    _violins(spec, table, out / "errors.png")
    _tornado(spec, summary, out / "sensitivity.png")
    _sweep(spec, table, out / "sweep.png")
    if csv:
        import pyarrow.csv as pcsv

        write_atomic(out / "trials.csv", lambda tmp: pcsv.write_csv(table, tmp))
    return summary
