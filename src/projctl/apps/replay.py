r"""A run's 3-D replay in one self-contained HTML page (``projctl view``, ``--html``).

The scene is built with meshcat, the Pinocchio ecosystem's viewer, through its own Python API
(``meshcat.Visualizer``, its geometries and its ``Animation``), recorded in-process instead
of sent to a server: :class:`_RecordingWindow` keeps the viewer's commands as meshcat's
server does, and the page carries meshcat's viewer script and those commands inline, as
meshcat's ``static_html`` does. Nothing is fetched when the page opens, and nothing needs to
be started to write it.

The page shows:
* the logged motion, with meshcat's play and pause controls and its time slider;
* the bodies: the URDF's visual geometry where the robot file has it (boxes, cylinders,
  spheres, meshes that are present), else capsules between the joints. Motors are orange,
  passive joints blue;
* the closure frames (green: frame a, red: frame b) and the task frame (violet) with its
  path (violet) and desired path (grey) where the task is a translation;
* beside it, the run's figures (tracking, motor torques with limits, the margins with the
  near-singular stretches shaded), its metrics and its verdicts.

The motion is shown at up to :data:`FPS` frames per second and :data:`MAX_FRAMES` frames; a
longer run is subsampled further, and the page says so.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from ..control.laws import DEFAULT_SINGULAR_MARGIN  # noqa: E402
from ..errors import InputError  # noqa: E402
from ..model.frames import FrameTask  # noqa: E402
from ..model.mechanism import Mechanism  # noqa: E402
from ..simulation.storage import write_text_atomic  # noqa: E402

FPS = 30
"""Frames per second of the replay."""
MAX_FRAMES = 900
"""The most frames a page holds (30 s at :data:`FPS`); a longer run is shown at a lower rate."""

_ORANGE, _BLUE, _GREY, _GREEN, _RED, _VIOLET = 0xE6862E, 0x3A78C2, 0x9A9A9A, 0x2CA02C, 0xD62728, 0x8E44AD


class _RecordingWindow:
    """What meshcat's ``Visualizer`` sends to, kept in memory as meshcat's server keeps it: the
    scene tree's latest object, properties, transform and animation per path."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind, path = data["type"], [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed

    def commands(self) -> list[bytes]:
        """The commands that rebuild the scene, in meshcat's order (objects, properties,
        transforms, animations, walking the tree)."""
        from meshcat.servers.tree import walk

        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out += node.properties
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out


def _viewer_script() -> str:
    """meshcat's viewer, as its package ships it (what its server serves and ``static_html`` inlines)."""
    import meshcat

    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


def _segment(p: np.ndarray) -> np.ndarray:
    """The transform placing meshcat's cylinder (along y, centred) on the segment 0 -> p."""
    length = float(np.linalg.norm(p))
    T = np.eye(4)
    T[:3, 3] = 0.5 * p
    y = np.array([0.0, 1.0, 0.0])
    d = p / length
    axis = np.cross(y, d)
    s, c = float(np.linalg.norm(axis)), float(y @ d)
    if s < 1e-12:
        R = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        R = pin.AngleAxis(math.atan2(s, c), axis / s).matrix()
    T[:3, :3] = R
    return T


def _placement(M: pin.SE3) -> np.ndarray:
    return np.asarray(M.homogeneous)


def _visual_geometry(mech: Mechanism):
    """The URDF's visual GeometryModel, or (None, why not)."""
    if mech.urdf is None:
        return None, "no URDF: bodies drawn as capsules between the joints"
    try:
        geom = pin.buildGeomFromUrdf(mech.model, str(mech.urdf), pin.GeometryType.VISUAL,
                                     package_dirs=[str(mech.urdf.parent)])
    except Exception as exc:  # missing meshes, unreadable files: say so, draw capsules
        why = " ".join(str(exc).split())[:100]
        return None, f"the URDF's visual geometry cannot be read ({type(exc).__name__}: {why}): capsules drawn"
    if geom.ngeoms == 0:
        return None, "the URDF has no visual geometry: bodies drawn as capsules between the joints"
    return geom, "bodies from the URDF's visual geometry"


def _meshcat_geometry(obj):
    """meshcat geometry for a Pinocchio visual object (None where it has no counterpart)."""
    import meshcat.geometry as g

    shape = obj.geometry
    kind = type(shape).__name__
    if kind == "Box":
        return g.Box(list(2.0 * np.asarray(shape.halfSide))), np.eye(4)
    if kind == "Sphere":
        return g.Sphere(float(shape.radius)), np.eye(4)
    if kind in ("Cylinder", "Capsule"):
        # Pinocchio's cylinders lie along z, meshcat's along y.
        R = np.eye(4)
        R[:3, :3] = pin.utils.rotate("x", math.pi / 2)
        return g.Cylinder(2.0 * float(shape.halfLength), float(shape.radius)), R
    path = Path(getattr(obj, "meshPath", "") or "")
    if path.is_file():
        suffix = path.suffix.lower()
        loaders = {".stl": g.StlMeshGeometry, ".obj": g.ObjMeshGeometry, ".dae": g.DaeMeshGeometry}
        if suffix in loaders:
            S = np.eye(4)
            S[:3, :3] = np.diag(np.asarray(obj.meshScale, dtype=float))
            return loaders[suffix].from_file(str(path)), S
    return None


def _scene(mech: Mechanism, q_frames: np.ndarray, q_log: np.ndarray, x_d: np.ndarray, task: str | None,
           fps: float) -> tuple[list[bytes], str]:
    """The meshcat commands of the scene and its animation, and a note on how bodies are drawn."""
    import warnings

    with warnings.catch_warnings():  # meshcat's server module, imported with it, uses a deprecated pyzmq API
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
    import meshcat.geometry as g
    from meshcat.animation import Animation

    model = mech.model
    data = model.createData()
    win = _RecordingWindow()
    vis = meshcat.Visualizer(window=win)
    # The scale of the drawing: the spread of the joints and frames at home.
    pin.framesForwardKinematics(model, data, mech.home)
    points = np.array([data.oMi[j].translation for j in range(model.njoints)]
                      + [data.oMf[f].translation for f in range(model.nframes)])
    lo, hi = points.min(axis=0), points.max(axis=0)
    extent = max(float(np.linalg.norm(hi - lo)), 1e-3)
    centre = 0.5 * (lo + hi)
    radius = max(0.01 * extent, 1e-4)
    root = vis["projctl"]
    shift = np.eye(4)
    shift[:3, 3] = -centre
    root.set_transform(shift)
    grey = g.MeshLambertMaterial(color=_GREY)
    active = set(int(model.joints[model.getJointId(n)].idx_q) for n in mech.active_names)
    geom, note = _visual_geometry(mech)
    frames_of_interest: dict[int, int] = {}  # frame id -> colour
    for c in mech.closures:
        frames_of_interest[model.getFrameId(c.frame_a)] = _GREEN
        if c.frame_b is not None:
            frames_of_interest[model.getFrameId(c.frame_b)] = _RED
    task_map = mech.tasks.get(task) if task else None
    task_frame = model.getFrameId(task_map.frame_a) if isinstance(task_map, FrameTask) else None
    if task_frame is not None:
        frames_of_interest[task_frame] = _VIOLET
    for j in range(1, model.njoints):
        body = root["bodies"][f"{j:03d}_{model.names[j]}"]
        colour = _ORANGE if int(model.joints[j].idx_q) in active else _BLUE
        body["joint"].set_object(g.Sphere(2.2 * radius), g.MeshLambertMaterial(color=colour))
        if geom is None:
            ends = [model.jointPlacements[c].translation for c in range(1, model.njoints) if model.parents[c] == j]
            ends += [model.frames[f].placement.translation for f in range(model.nframes)
                     if model.frames[f].parentJoint == j and model.frames[f].type == pin.FrameType.OP_FRAME]
            for k, p in enumerate(ends):
                p = np.asarray(p, dtype=float)
                if np.linalg.norm(p) > 1e-6:
                    body[f"link{k}"].set_object(g.Cylinder(float(np.linalg.norm(p)), radius), grey)
                    body[f"link{k}"].set_transform(_segment(p))
                    body[f"end{k}"].set_object(g.Sphere(radius), grey)
                    tip = np.eye(4)
                    tip[:3, 3] = p
                    body[f"end{k}"].set_transform(tip)
        for f, fcolour in frames_of_interest.items():
            if model.frames[f].parentJoint == j:
                marker = body[f"frame_{model.frames[f].name}"]
                marker.set_object(g.Sphere(1.6 * radius), g.MeshLambertMaterial(color=fcolour))
                marker.set_transform(_placement(model.frames[f].placement))
    if geom is not None:
        for k, obj in enumerate(geom.geometryObjects):
            shape = _meshcat_geometry(obj)
            if shape is None or obj.parentJoint == 0:
                continue
            geometry, local = shape
            j = obj.parentJoint
            node = root["bodies"][f"{j:03d}_{model.names[j]}"][f"visual{k}"]
            node.set_object(geometry, g.MeshLambertMaterial(color=_GREY, opacity=0.9))
            node.set_transform(_placement(obj.placement) @ local)
    # Fixed joints' parents: a grey marker at each joint on the ground.
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            base = root["ground"][f"{j:03d}"]
            base.set_object(g.Box([3 * radius, 3 * radius, 3 * radius]), grey)
            base.set_transform(_placement(model.jointPlacements[j]))
    # The task frame's path, and the desired path where the task is a translation in world axes.
    if task_frame is not None:
        path = []
        for q in q_log:
            pin.framesForwardKinematics(model, data, q)
            path.append(data.oMf[task_frame].translation.copy())
        path_arr = np.array(path)
        root["paths"]["actual"].set_object(g.Line(g.PointsGeometry(path_arr.T.astype(np.float32)),
                                                 g.LineBasicMaterial(color=_VIOLET, linewidth=2)))
        assert isinstance(task_map, FrameTask)
        if task_map.translation and task_map.frame_b is None and x_d.shape[0] == path_arr.shape[0]:
            R, p0 = task_map.axes, task_map.target.translation
            local = (path_arr - p0) @ R  # R^T (p - p0), row-wise
            for i, comp in enumerate(task_map.translation):
                local[:, comp] = x_d[:, i]
            desired = local @ R.T + p0
            root["paths"]["desired"].set_object(g.Line(g.PointsGeometry(desired.T.astype(np.float32)),
                                                      g.LineBasicMaterial(color=0x555555, linewidth=1)))
    # A prismatic joint's travel: a segment from where it sits at zero to where it is, in the
    # world, whose length follows the joint (a unit cylinder scaled along its axis).
    sliders = [j for j in range(1, model.njoints) if model.joints[j].shortname().startswith("JointModelP")]
    for j in sliders:
        colour = _ORANGE if int(model.joints[j].idx_q) in active else _GREY
        root["slides"][f"{j:03d}"].set_object(g.Cylinder(1.0, 1.3 * radius), g.MeshLambertMaterial(color=colour))

    def slide(j: int) -> tuple[np.ndarray, float]:
        a = (data.oMi[model.parents[j]] * model.jointPlacements[j]).translation
        b = data.oMi[j].translation
        length = float(np.linalg.norm(b - a))
        T = _segment(b - a) if length > 1e-9 else np.eye(4)
        T[:3, 3] = 0.5 * (a + b)
        return T, max(length, 1e-9)

    # The animation: each body's placement at each frame.
    anim = Animation(default_framerate=fps)
    for i, q in enumerate(q_frames):
        pin.forwardKinematics(model, data, q)
        with anim.at_frame(vis, i) as frame:
            for j in range(1, model.njoints):
                frame["projctl"]["bodies"][f"{j:03d}_{model.names[j]}"].set_transform(_placement(data.oMi[j]))
            for j in sliders:
                T, length = slide(j)
                node = frame["projctl"]["slides"][f"{j:03d}"]
                node.set_transform(T)
                node.set_property("scale", "vector3", [1.0, length, 1.0])
    # The first pose without the animation too (what a page shows before it plays).
    pin.forwardKinematics(model, data, q_frames[0])
    for j in range(1, model.njoints):
        root["bodies"][f"{j:03d}_{model.names[j]}"].set_transform(_placement(data.oMi[j]))
    for j in sliders:
        T, length = slide(j)
        root["slides"][f"{j:03d}"].set_transform(T @ np.diag([1.0, length, 1.0, 1.0]))
    vis.set_animation(anim, play=True, repetitions=1000)
    # The camera: the mechanism centred, seen from a corner (meshcat's camera frame is y-up).
    d = 0.75 * extent
    vis["/Cameras/default/rotated/<object>"].set_property("position", [d, 0.7 * d, d])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    return win.commands(), note


def _figure_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return buf.getvalue()


def _near_spans(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    spans, start = [], None
    for ti, m in zip(t, mask):
        if m and start is None:
            start = ti
        elif not m and start is not None:
            spans.append((start, ti))
            start = None
    if start is not None:
        spans.append((start, t[-1]))
    return spans


MANY = 8
"""Above this many series a figure colours them by index with a colorbar, not a legend."""


def _series(ax, count: int, label) -> list:
    """The colours of ``count`` series; above :data:`MANY`, a colour map with its colorbar
    (index from 1) stands for the legend, which ``label(i)`` would otherwise give."""
    if count <= MANY:
        return [None] * count
    cmap = plt.get_cmap("viridis")
    norm = plt.Normalize(1, count)
    plt.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label(None), pad=0.01)
    return [cmap(norm(i + 1)) for i in range(count)]


def _units_text(units) -> str:
    return ", ".join(dict.fromkeys(units)) if units else "m or rad"


def run_figures(log: dict, limit: np.ndarray | None, margin: float = DEFAULT_SINGULAR_MARGIN,
                task_units: tuple[str, ...] | None = None,
                motor_units: tuple[str, ...] | None = None) -> list[tuple[str, bytes]]:
    """The figures a user looks at first, as PNG bytes by name: ``tracking`` (the task and its
    error), ``torques`` (the motor torques with their limits), ``margins`` (the three margins
    along the run, near-singular stretches shaded). ``projctl simulate`` writes them.

    ``task_units`` and ``motor_units`` (one per task row, one per motor: "m", "rad"; "N m",
    "N") label the axes; the error of positions and of angles is drawn apart. Above
    :data:`MANY` series, a colour map and its colorbar replace the legend."""
    t = log["t"]
    status = np.asarray(log["status"]).astype(str)
    spans = _near_spans(t, status == "near-singular")
    out = []
    fig, axes = plt.subplots(2, 1, figsize=(6, 4.2), sharex=True)
    x, xd = log["x"], log["x_d"]
    k = x.shape[1]
    units = list(task_units) if task_units is not None and len(task_units) == k else None
    colours = _series(axes[0], k, lambda i: "task row")
    for i in range(k):
        axes[0].plot(t, x[:, i], lw=1.2, color=colours[i], label=f"x{i}" + (f" [{units[i]}]" if units else ""))
        axes[0].plot(t, xd[:, i], "k--", lw=0.8)
    axes[0].set_ylabel(f"task x, x_d (dashed) [{_units_text(units)}]")
    if 0 < k <= MANY:
        axes[0].legend(fontsize=7, ncol=4)
    groups = {u: [i for i in range(k) if units[i] == u] for u in dict.fromkeys(units)} if units else {"": list(range(k))}
    for unit, rows in groups.items():
        e = np.linalg.norm(x[:, rows] - xd[:, rows], axis=1)
        axes[1].semilogy(t, np.maximum(e, 1e-12), lw=1.0, label=f"positions [{unit}]" if unit == "m" else
                         f"angles [{unit}]" if unit == "rad" else None)
    axes[1].set_ylabel(f"||x - x_d|| [{_units_text(units)}]")
    if len(groups) > 1:
        axes[1].legend(fontsize=7)
    axes[1].set_xlabel("t [s]")
    axes[0].set_title("Does it track? The task and its error")
    out.append(("tracking", _figure_png(fig)))
    fig, ax = plt.subplots(figsize=(6, 3))
    tau = log["tau_a"]
    n = tau.shape[1]
    motors = list(motor_units) if motor_units is not None and len(motor_units) == n else None
    colours = _series(ax, n, lambda i: "motor")
    for i in range(n):
        line, = ax.plot(t, tau[:, i], lw=1.0, color=colours[i],
                        label=f"motor {i + 1}" + (f" [{motors[i]}]" if motors and len(set(motors)) > 1 else ""))
        if limit is not None:
            ax.axhline(float(limit[i]), color=line.get_color(), ls=":", lw=0.8)
            ax.axhline(-float(limit[i]), color=line.get_color(), ls=":", lw=0.8)
    ax.set_title("Are the motors within their limits (dotted)?")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"tau_a [{_units_text(motors) if motors else 'N m or N'}]")
    if n <= MANY:
        ax.legend(fontsize=7, ncol=4)
    out.append(("torques", _figure_png(fig)))
    fig, ax = plt.subplots(figsize=(6, 3))
    for key, label in (("assumption1_margin", "Assumption 1, sigma_min(A_p)"),
                       ("actuation_margin", "actuation, sigma_min(Z_a)"), ("task_margin", "task, sigma_min(Lambda P)")):
        values = np.asarray(log[key], dtype=float)
        ax.semilogy(t, np.where(np.isfinite(values), np.maximum(values, 1e-16), np.nan), lw=1.0, label=label)
    ax.axhline(margin, color="k", ls=":", lw=0.8, label=f"singular_margin {margin:g}")
    for a, b in spans:
        ax.axvspan(a, b, color="tab:red", alpha=0.2, lw=0)
    ax.set_title("How close to a singularity? (near-singular stretches shaded)")
    ax.set_xlabel("t [s]")
    # (sigma_min(Z_a) is dimensionless; the others carry their rows' units: m or rad per rad)
    ax.set_ylabel("smallest singular value\n[1, m/rad]", fontsize=8)
    ax.legend(fontsize=7)
    out.append(("margins", _figure_png(fig)))
    return out


def _verdicts(log: dict, margin: float) -> list[str]:
    t = log["t"]
    status = np.asarray(log["status"]).astype(str)
    out = []
    names, counts = np.unique(status, return_counts=True)
    out.append("step statuses: " + ", ".join(f"{n} {c}" for n, c in zip(names, counts)))
    for key, label in (("assumption1_margin", "Assumption 1 margin"), ("actuation_margin", "actuation margin"),
                       ("task_margin", "task margin")):
        v = np.asarray(log[key], dtype=float)
        finite = np.isfinite(v)
        if finite.any():
            i = int(np.argmin(np.where(finite, v, np.inf)))
            out.append(f"smallest {label}: {v[i]:.3g} at t = {t[i]:.3f} s"
                       + (" (below singular_margin)" if v[i] < margin else ""))
    spans = _near_spans(t, status == "near-singular")
    out.append("near-singular: " + ("never" if not spans else
                                    ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in spans[:10])))
    spans = _near_spans(t, status == "runaway")
    if spans:
        out.append("runaway (the law asked more than a period can take): "
                   + ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in spans[:10]))
    phi = np.asarray(log["phi"])
    out.append(f"largest closure residual |phi|: {np.abs(phi).max() if phi.size else 0.0:.2e}")
    return out


def _metrics_rows(metrics: dict) -> str:
    rows = []
    for k, v in metrics.items():
        if isinstance(v, dict):
            continue
        if isinstance(v, float):
            text = f"{v:.6g}"
        elif isinstance(v, list):
            text = ", ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in v)
        else:
            text = str(v)
        rows.append(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(text)}</td></tr>")
    return "\n".join(rows)


def replay_page(mech: Mechanism, log: dict, metrics: dict | None = None, title: str | None = None,
                task: str | None = None, limit: np.ndarray | None = None,
                singular_margin: float = DEFAULT_SINGULAR_MARGIN) -> str:
    """The HTML of a run's replay (see the module docstring).

    Args:
        mech: the mechanism of the run (its model draws the bodies).
        log: the run's arrays, as :meth:`projctl.simulation.Results.load_npz` returns them.
        metrics: the run's metrics (a table beside the replay).
        task: the task whose frame and path are drawn (default: the mechanism's first).
        limit: the motor limits [N m] drawn on the torque figure.
    """
    q = np.asarray(log.get("q"))
    t = np.asarray(log.get("t"))
    if q.ndim != 2 or q.shape[1] != mech.N or t.shape[0] != q.shape[0] or t.size == 0:
        raise InputError(f"the log does not belong to {mech.name!r}: its q is {q.shape}, the mechanism has "
                         f"N = {mech.N} coordinates")
    duration = float(t[-1] - t[0])
    frames = min(MAX_FRAMES, max(2, int(round(duration * FPS)) + 1))
    fps = FPS if frames < MAX_FRAMES else max((frames - 1) / max(duration, 1e-9), 1e-3)
    idx = np.unique(np.linspace(0, t.size - 1, frames).round().astype(int))
    path_idx = np.unique(np.linspace(0, t.size - 1, min(t.size, 2000)).round().astype(int))
    task = task or (next(iter(mech.tasks)) if mech.tasks else None)
    x_d = np.asarray(log.get("x_d", np.zeros((t.size, 0))))
    commands, note = _scene(mech, q[idx], q[path_idx], x_d[path_idx] if x_d.ndim == 2 else x_d, task, fps)
    shown = (f"{t.size} logged samples shown as {idx.size} frames at {fps:.3g} frames per second"
             + (" (subsampled: the run is longer than the page holds)" if frames == MAX_FRAMES else ""))
    units = (metrics or {}).get("task_units")
    motors = (metrics or {}).get("motor_units") or list(mech.motor_units)
    figures = run_figures(log, limit, singular_margin, tuple(units) if isinstance(units, list) else None,
                          tuple(motors) if isinstance(motors, list) else None)
    verdicts = _verdicts(log, singular_margin)
    name = title or mech.name
    blobs = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in commands)
    figs = "\n".join(f'<img alt="{key}" src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}">'
                     for key, png in figures)
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html.escape(name)}: projctl replay</title>
<style>
body {{ margin: 0; font-family: sans-serif; font-size: 13px; }}
#meshcat-pane {{ position: fixed; left: 0; top: 0; width: 62vw; height: 100vh; overflow: hidden; }}
#side {{ position: fixed; right: 0; top: 0; width: 38vw; height: 100vh; overflow-y: auto; padding: 8px 12px;
        box-sizing: border-box; background: #fafafa; border-left: 1px solid #ddd; }}
#side img {{ width: 100%; }}
table {{ border-collapse: collapse; }} td {{ border-bottom: 1px solid #e4e4e4; padding: 1px 6px; }}
body > .dg.main {{ right: 38vw !important; }}  /* meshcat's controls on the viewer, not on the side panel */
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="side">
<h2>{html.escape(name)}</h2>
<p>{html.escape(shown)}. {html.escape(note)}. Orange: motors; blue: passive joints; green and red: the closure
frames; violet: the task frame and its path (grey: the desired path). Play, pause and the time slider
are in the Animations panel of the controls, open at the viewer's top right.</p>
<h3>Verdicts</h3><ul>{"".join(f"<li>{html.escape(v)}</li>" for v in verdicts)}</ul>
{figs}
<h3>Metrics</h3><table>{_metrics_rows(metrics or {})}</table>
</div>
<script>{_viewer_script()}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [{blobs}];
for (const c of commands) {{
  const bytes = Uint8Array.from(atob(c), ch => ch.charCodeAt(0));
  viewer.handle_command_bytearray(bytes);
}}
// play, pause and the time slider in sight: meshcat's controls open, its Animations folder open
viewer.gui.open();
if (viewer.gui.__folders && viewer.gui.__folders["Scene"]) viewer.gui.__folders["Scene"].close();
if (viewer.animator && viewer.animator.folder) viewer.animator.folder.open();
</script>
</body>
</html>
"""


def write_replay(mech: Mechanism, log: dict, path: str | Path, **options) -> Path:
    """Write :func:`replay_page` to ``path`` (atomically)."""
    return write_text_atomic(path, replay_page(mech, log, **options))


def _mechanism_of(metrics: dict, folder: Path) -> Mechanism:
    from .. import mechanisms
    from ..model.files import load_robot

    source = metrics.get("source") or metrics.get("mechanism")
    if isinstance(source, str) and source in mechanisms.names():
        return mechanisms.load(source)
    if isinstance(source, str) and Path(source).is_dir():
        if metrics.get("floating"):  # (simulate --floating [--contacts]: stood the same way again)
            from ..model.legged import flat_feet

            contacts = metrics.get("contacts")
            return load_robot(source, floating=True, contacts=flat_feet(contacts) if contacts else None)
        return load_robot(source)
    raise InputError(f"{folder}/metrics.json names the mechanism {source!r}, which is neither a built-in nor a robot "
                     "folder that exists here")


LOG_ARRAYS = ("t", "q", "tau_a", "x", "x_d", "phi", "status", "assumption1_margin", "actuation_margin",
              "task_margin")
"""What a replay page reads of a run's log."""


def read_log(path: Path, mech: Mechanism) -> dict[str, np.ndarray]:
    """A run's log (``log.npz``) checked against the mechanism it is drawn on: a readable npz
    with :data:`LOG_ARRAYS`, of this mechanism (its name and passive joints, as the log
    records them), with one row per sample of the right width, and finite numbers.

    Raises:
        InputError: naming the file and what is wrong.
    """
    import zipfile

    try:
        with np.load(path, allow_pickle=False) as f:
            log = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path} is not a readable .npz log ({type(exc).__name__}: {exc}); rerun projctl "
                         "simulate to write it again") from exc
    missing = [k for k in LOG_ARRAYS if k not in log]
    if missing:
        raise InputError(f"{path} lacks the arrays {missing}: it is not a log written by projctl simulate")
    name = str(log["mechanism"]) if "mechanism" in log else None
    if name is not None and name != mech.name:
        raise InputError(f"{path} is a log of the mechanism {name!r}, but its folder's metrics.json names "
                         f"{mech.name!r}: the log would be drawn on the wrong mechanism")
    if "passive" in log and list(np.asarray(log["passive"]).ravel()) != list(mech.passive):
        raise InputError(f"{path}: its passive joints {np.asarray(log['passive']).tolist()} are not "
                         f"{mech.name!r}'s {mech.passive.tolist()}: a log of another model")
    k = np.asarray(log["t"]).shape[0] if np.ndim(log["t"]) == 1 else -1
    shapes = {"t": (k,), "q": (k, mech.N), "tau_a": (k, mech.n), "status": (k,), "assumption1_margin": (k,),
              "actuation_margin": (k,), "task_margin": (k,)}
    for key, shape in shapes.items():
        if k < 1 or np.shape(log[key]) != shape:
            raise InputError(f"{path}: {key} has shape {np.shape(log[key])}, expected {shape} (samples x "
                             f"{mech.name!r}'s coordinates or motors): a truncated log, or another mechanism's")
    for key in ("x", "x_d", "phi"):
        if np.shape(log[key])[:1] != (k,):
            raise InputError(f"{path}: {key} has {np.shape(log[key])[:1]} rows, expected {k}")
    if np.asarray(log["status"]).dtype.kind not in "US":
        raise InputError(f"{path}: status holds {np.asarray(log['status']).dtype} values, not the status names")
    for key in ("t", "q", "tau_a", "x", "x_d", "phi"):
        values = np.asarray(log[key])
        if values.dtype.kind not in "fiu" or not np.all(np.isfinite(values)):
            raise InputError(f"{path}: {key} holds non-finite or non-numeric values: a log is written with finite "
                             "numbers only; rerun projctl simulate")
    return log


INDEX_COLUMNS = (("tracking_error_rms_m", "rms error [mm]", 1e3), ("tracking_error_max_m", "max error [mm]", 1e3),
                 ("constraint_violation_max", "max |phi| [m, rad]", 1.0),
                 ("torque_norm_rms_Nm", "rms ||tau_a|| [N m]", 1.0),
                 ("passive_estimate_error_final_rad", "final passive estimate error [rad]", 1.0),
                 ("wall_time_s", "wall time [s]", 1.0))
"""The columns of a reproduce folder's index: the metric, its heading with its unit, its scale."""


def _index_page(folder: Path, name: str, metrics: dict, pages: list[Path]) -> str:
    """The index of a ``projctl reproduce`` folder: a table of the runs' metrics (with their
    units, each run linked to its replay page) and every figure of the folder."""
    runs = metrics["runs"]
    columns = [c for c in INDEX_COLUMNS if any(isinstance(r, dict) and c[0] in r for r in runs.values())]
    replay = {p.stem for p in pages}
    head = "".join(f"<th>{html.escape(title)}</th>" for _, title, _ in columns)
    rows = []
    for run, values in runs.items():
        label = (f'<a href="{html.escape(run)}.html">{html.escape(run)}</a>' if run in replay else html.escape(run))
        cells = []
        for key, _, scale in columns:
            v = values.get(key) if isinstance(values, dict) else None
            cells.append(f"<td>{float(v) * scale:.4g}</td>" if isinstance(v, (int, float)) else "<td></td>")
        rows.append(f"<tr><td>{label}</td>{''.join(cells)}</tr>")
    facts = ", ".join(f"{k} {html.escape(str(metrics[k]))}" for k in ("plant", "duration_s", "rate_Hz") if k in metrics)
    figures = "".join(f'<figure><img src="{html.escape(p.name)}" alt="{html.escape(p.stem)}" style="max-width:100%">'
                      f"<figcaption>{html.escape(p.stem.replace('_', ' '))}</figcaption></figure>"
                      for p in sorted(folder.glob("*.png")) + sorted(folder.glob("*.gif")))
    style = ("body{font-family:sans-serif;max-width:1000px;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}td:first-child{text-align:left}")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>projctl: " + html.escape(name) + "</title>"
            f"<style>{style}</style></head><body><h2>{html.escape(name)}: the runs</h2><p>{facts}. Each run's "
            f"name opens its 3-D replay.</p><table><tr><th>run</th>{head}</tr>{''.join(rows)}</table>"
            f"<h3>Figures</h3>{figures}</body></html>")


def view(run_dir: str | Path, progress: bool = False) -> list[Path]:
    """Write the replay page(s) of a run folder: ``replay.html`` for a ``projctl simulate`` folder;
    one page per run and an ``index.html`` for a ``projctl reproduce`` folder (``progress``: a
    bar over its runs)."""
    folder = Path(run_dir)
    meta = folder / "metrics.json"
    if not meta.is_file():
        raise InputError(f"{folder} has no metrics.json: name a folder written by projctl simulate or reproduce")
    try:
        metrics = json.loads(meta.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{meta} is not readable JSON ({exc})") from exc
    if not isinstance(metrics, dict):
        raise InputError(f"{meta} must hold a JSON object (the metrics projctl simulate writes), got a "
                         f"{type(metrics).__name__}")
    mech = _mechanism_of(metrics, folder)
    if "runs" in metrics and isinstance(metrics["runs"], dict):
        pages = []
        runs = metrics["runs"].items()
        if progress:
            from tqdm import tqdm

            runs = tqdm(list(runs), desc=f"view {mech.name}", unit="page", leave=False)
        for name, run_metrics in runs:
            log_path = folder / f"{name}.npz"
            if not log_path.is_file():
                continue
            log = read_log(log_path, mech)
            page = write_replay(mech, log, folder / f"{name}.html", metrics=run_metrics,
                                title=f"{mech.name}: run {name}", limit=_limit(run_metrics, mech))
            pages.append(page)
        return [*pages, write_text_atomic(folder / "index.html", _index_page(folder, mech.name, metrics, pages))]
    log_path = folder / "log.npz"
    if not log_path.is_file():
        raise InputError(f"{folder} has no log.npz: name a folder written by projctl simulate")
    return [write_replay(mech, read_log(log_path, mech), folder / "replay.html", metrics=metrics,
                         title=f"{mech.name}: {metrics.get('law', '')} law, {metrics.get('allocation', '')}",
                         limit=_limit(metrics, mech))]


def _limit(metrics: dict, mech: Mechanism) -> np.ndarray | None:
    """The run's motor limits [N m or N, per motor_units]: its metrics' ``effort_limit``
    (``torque_limit_Nm`` in a reproduce folder, whose motors are revolute), else the
    mechanism's."""
    value = metrics.get("effort_limit", metrics.get("torque_limit_Nm"))
    if value is None:
        return mech.torque_limit
    try:
        return np.broadcast_to(np.asarray(value, dtype=float), (mech.n,)).copy()
    except ValueError:
        return mech.torque_limit


CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""The headless browsers :func:`screenshot` looks for, in order."""


def find_browser() -> str | None:
    """The path of a Chromium-family browser on this machine, or None."""
    import shutil

    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(page: str | Path, png: str | Path, after_ms: int = 1000, size: tuple[int, int] = (1200, 700),
               net_log: str | Path | None = None, timeout: float = 120.0) -> Path:
    """A screenshot of ``page`` in headless Chromium, ``after_ms`` [ms] of the page's (virtual)
    time after it loads: the animation has played that long. WebGL runs on SwiftShader (no GPU
    needed). ``net_log``: where Chromium writes its network log (every request it made).

    Raises:
        InputError: no Chromium-family browser is installed, or it wrote no screenshot.
    """
    import subprocess

    browser = find_browser()
    if browser is None:
        raise InputError(f"no headless browser found (looked for {', '.join(CHROMIUM_NAMES)}); on Debian: "
                         "apt-get install chromium")
    png = Path(png).resolve()
    args = [browser, "--headless", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
            "--hide-scrollbars", "--mute-audio", f"--window-size={size[0]},{size[1]}",
            # The browser's own traffic (updates, time sync, dictionaries) is switched off, so that
            # a network log shows only what the page asks for.
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-default-apps", "--disable-domain-reliability", "--no-first-run",
            "--disable-client-side-phishing-detection", "--disable-features=Translate,OptimizationHints,SpellCheck",
            "--host-resolver-rules=MAP * ~NOTFOUND",  # and no name resolves: nothing can leave
            f"--virtual-time-budget={int(after_ms)}", f"--screenshot={png}"]
    if net_log is not None:
        args.append(f"--log-net-log={Path(net_log).resolve()}")
    args.append(Path(page).resolve().as_uri())
    subprocess.run(args, capture_output=True, timeout=timeout, check=False)
    if not png.is_file():
        raise InputError(f"{browser} wrote no screenshot of {page}")
    return png
