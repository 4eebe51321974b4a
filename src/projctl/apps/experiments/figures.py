"""Figures of the reproduction (PNG) and the animation (GIF), with matplotlib (Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...simulation.storage import write_atomic  # noqa: E402
from .paper import SETTLE_THRESHOLD, TORQUE_LIMIT, nonredundant_instants  # noqa: E402

MOTORS = ("motor 1", "motor 2", "motor 3")


FIGURES = ("fig4_tracking.png", "tracking_error.png", "fig5_joints.png", "fig6_torques_projected.png",
           "fig7_torques_unprojected.png", "fig8_torque_norms.png", "bounded_allocation.png", "estimator.png",
           "setpoint.png", "animation.gif")
"""Every file :func:`write_all` may write."""


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Lay out ``fig``, write it to ``path`` as PNG atomically, and close it."""
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    plt.close(fig)
    return path


def _mark(ax, duration: float) -> None:
    for i, t in enumerate(nonredundant_instants(duration)):
        ax.axvline(t, color="0.5", ls=":", lw=1, label="q1 = q4 = 0" if i == 0 else None)


def tracking(runs, out: Path, duration: float) -> list[Path]:
    paths = []
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    c = runs["consistent"].results
    p = runs["paper"].results
    for j, lab in enumerate(("x_A", "y_A")):
        ax = axes[j]
        ax.plot(c.t, c.x_d[:, j] * 1e3, "k--", lw=1.2, label="desired")
        ax.plot(p.t, p.x[:, j] * 1e3, lw=1, label='law "paper" (18)')
        ax.plot(c.t, c.x[:, j] * 1e3, lw=1, label='law "consistent"')
        ax.set_ylabel(f"{lab} [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("t [s]")
    fig.suptitle("Task-space tracking (Fig. 4)")
    paths.append(save_figure(fig, out / "fig4_tracking.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(p.t, np.maximum(p.tracking_error, 1e-12) * 1e3, label='law "paper" (18)')
    ax.semilogy(c.t, np.maximum(c.tracking_error, 1e-12) * 1e3, label='law "consistent"')
    _mark(ax, duration)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||x - x_d|| [mm]")
    ax.set_title("Tracking error")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, out / "tracking_error.png"))
    return paths


def joints(runs, out: Path, duration: float) -> Path:
    r = runs["consistent"].results
    fig, ax = plt.subplots(figsize=(7, 3.8))
    q = r.q  # continuous in time (no wrapping); q(0) of the reconstruction lies in (-pi, pi]
    for i in range(q.shape[1]):
        ax.plot(r.t, q[:, i], label=f"q{i + 1}" + (" (passive)" if i == 3 else ""))
    _mark(ax, duration)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint angle [rad]")
    ax.set_title("Joint angles (Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    return save_figure(fig, out / "fig5_joints.png")


def torques(runs, out: Path, duration: float) -> list[Path]:
    r = runs["consistent"]
    tau = r.results.tau_a
    un = r.results.meta["unprojected_tau"]
    t = r.results.t
    paths = []
    for data, title, fname in ((tau, "Joint torques with projection (Fig. 6)", "fig6_torques_projected.png"),
                               (un, "Joint torques without projection (Fig. 7)", "fig7_torques_unprojected.png")):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for i in range(data.shape[1]):
            ax.plot(t, data[:, i], label=MOTORS[i])
        _mark(ax, duration)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("torque [N m]")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(save_figure(fig, out / fname))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, np.linalg.norm(un, axis=1), label="unprojected")
    ax.plot(t, np.linalg.norm(tau, axis=1), label="projected, minimum norm (15)")
    _mark(ax, duration)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||tau_a|| [N m]")
    ax.set_title("Euclidean norm of joint torques (Fig. 8)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, out / "fig8_torque_norms.png"))
    return paths


def bounded(runs, out: Path, duration: float) -> Path:
    mn = runs["consistent"].results
    b = runs["bounded"].results
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i in range(b.tau_a.shape[1]):
        line, = axes[0].plot(mn.t, mn.tau_a[:, i], ls="--", lw=0.8, label=f"{MOTORS[i]}, minimum norm")
        axes[0].plot(b.t, b.tau_a[:, i], color=line.get_color(), lw=1.2, label=f"{MOTORS[i]}, bounded (16)")
    for s in (1, -1):
        axes[0].axhline(s * TORQUE_LIMIT, color="r", lw=1, label="limit +-3.2 N m" if s == 1 else None)
    axes[0].set_ylabel("torque [N m]")
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].grid(alpha=0.3)
    axes[0].set_title("Bounded allocation against the torque limit")
    axes[1].semilogy(b.t, np.maximum(b.tracking_error, 1e-12) * 1e3, label="bounded")
    axes[1].semilogy(mn.t, np.maximum(mn.tracking_error, 1e-12) * 1e3, label="minimum norm")
    axes[1].set_ylabel("||x - x_d|| [mm]")
    axes[1].set_xlabel("t [s]")
    axes[1].grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=8)
    return save_figure(fig, out / "bounded_allocation.png")


def estimator(runs, out: Path) -> Path:
    r = runs["estimator"].results
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(r.t, np.maximum(r.estimate_error, 1e-14), label="|qhat_4 - q_4|")
    ax.semilogy(r.t, np.maximum(np.abs(r.phi).max(axis=1), 1e-14), lw=0.8, label="plant |phi| (true)")
    ax.axhline(SETTLE_THRESHOLD, color="r", ls="--", lw=1, label="1e-4 rad")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("error [rad]")
    ax.set_title("Passive-joint estimator (28), started 5 deg off")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save_figure(fig, out / "estimator.png")


def setpoint(runs, out: Path) -> Path:
    r = runs["setpoint"].results
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, lab in enumerate(("x_A", "y_A")):
        axes[0].plot(r.t, r.x[:, j] * 1e3, label=lab)
        axes[0].plot(r.t, r.x_d[:, j] * 1e3, "k--", lw=0.8)
    axes[0].set_ylabel("position [mm]")
    axes[0].set_title("Set-point regulation (23)/(27); dashed: set point")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3)
    axes[1].semilogy(r.t, np.maximum(r.tracking_error, 1e-12) * 1e3)
    axes[1].axhline(1.0, color="r", ls="--", lw=1, label="1 mm")
    axes[1].set_ylabel("||x - x_d|| [mm]")
    axes[1].set_xlabel("t [s]")
    axes[1].grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=8)
    return save_figure(fig, out / "setpoint.png")


def _animate_mujoco(mech, res, idx, path: Path, fps: int) -> bool:
    """MuJoCo offscreen frames into the GIF; False when no GL context is available."""
    from ...simulation.mujoco_plant import MujocoPlant, render_gif

    return render_gif(MujocoPlant(mech), res.q[idx], path, fps)


def animate(runs, out: Path, fps: int = 20) -> Path:
    """GIF of the mechanism following the path (consistent law): MuJoCo's rendering when the
    runs used the MuJoCo plant and a GL context exists, else a matplotlib drawing."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    r = runs["consistent"]
    mech = r.controller.mechanism
    res = r.results
    stride = max(1, int(round(1.0 / (fps * (res.t[1] - res.t[0])))))
    idx = np.arange(0, len(res), stride)
    path = out / "animation.gif"
    if res.meta.get("plant") == "mujoco" and _animate_mujoco(mech, res, idx, path, fps):
        return path
    frames = ["q1_tip", "q2_tip", "q3_tip", "q4_tip"]

    def points(q):
        return np.array([[0.0, 0.0]] + [mech.frame_position(q, f)[:2] for f in frames])

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.set_xlim(-0.4, 0.35)
    ax.set_ylim(-0.15, 0.4)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.axhline(mech.params.y_s, color="0.6", lw=3, alpha=0.5, label="slider rail")
    ax.plot(res.x_d[:, 0], res.x_d[:, 1], "k--", lw=0.8, label="desired path of A")
    chain, = ax.plot([], [], "o-", lw=2.5, color="tab:blue")
    pointA, = ax.plot([], [], "s", color="tab:red", label="A")
    trail, = ax.plot([], [], "-", color="tab:red", lw=0.8)
    title = ax.set_title("")
    ax.legend(loc="upper left", fontsize=7)

    def draw(k):
        i = idx[k]
        pts = points(res.q[i])
        chain.set_data(pts[:, 0], pts[:, 1])
        pointA.set_data([res.x[i, 0]], [res.x[i, 1]])
        trail.set_data(res.x[: i + 1, 0], res.x[: i + 1, 1])
        title.set_text(f"aghili-slider, t = {res.t[i]:.2f} s")
        return chain, pointA, trail, title

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False)
    write_atomic(path, lambda tmp: anim.save(tmp, writer=PillowWriter(fps=fps), dpi=70))
    plt.close(fig)
    return path


def write_all(runs, out: Path, duration: float, animation: bool = True) -> list[Path]:
    paths = tracking(runs, out, duration)
    paths.append(joints(runs, out, duration))
    paths += torques(runs, out, duration)
    paths.append(bounded(runs, out, duration))
    paths.append(estimator(runs, out))
    paths.append(setpoint(runs, out))
    if animation:
        paths.append(animate(runs, out))
    return paths
