"""Figures of a run, equivalents of the paper's Fig. 5 (serial), Fig. 6 (five-bar) and Fig. 7.

Every figure is drawn from ``RunRecord``s (the log), with the failure stages shaded: I drift (red),
II emergency (orange), III recovery (green). Several records can be overlaid (e.g. gain sets I and II,
or two model errors), as in the paper.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ft_bringup.run_record import RunRecord  # noqa: E402
from ft_bringup.summary import failure_timeline, reference_path, reference_path_time  # noqa: E402

STAGE_COLOURS = (("failure", "detected", "#f4a6a6", "I"), ("detected", "emergency_end", "#f8d49a", "II"),
                 ("emergency_end", "recovery_end", "#b9e4b0", "III"))


def _shade(ax: plt.Axes, rec: RunRecord) -> None:
    """Stages I-III of every failure as coloured bands; a safe stop as a dotted line."""
    for f in failure_timeline(rec):
        for a, b, colour, _ in STAGE_COLOURS:
            if f[a] is not None and f[b] is not None:
                ax.axvspan(f[a], f[b], color=colour, alpha=0.5, lw=0)
    stop = next((e for e in rec.events if e.get("event") == "SAFE_STOP"), None)
    if stop is not None:
        ax.axvline(stop["time_s"], color="k", ls=":", lw=1.2)
        ax.annotate("safe stop", (stop["time_s"], 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                    xytext=(3, -10), textcoords="offset points")


def _label(rec: RunRecord) -> str:
    g = rec.scenario.controller.gains
    me = rec.scenario.controller.model_error
    gains = f"gains {g}" if isinstance(g, str) else "gains custom"
    return f"{rec.scenario.name} ({gains}, err I {me.inertia:.0%} CoM {me.com:.0%})"


def ee_kinematics(rec: RunRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured end-effector pose, velocity and acceleration (finite differences of the true pose)."""
    pose = rec.ee_pose.copy()
    pose[:, 2] = np.unwrap(pose[:, 2])
    vel = np.gradient(pose, rec.dt_s, axis=0)
    acc = np.gradient(vel, rec.dt_s, axis=0)
    return pose, vel, acc


def reduced_joint_indices(rec: RunRecord) -> list[int]:
    """The joints the robot keeps after its failures (serial: the unlocked ones)."""
    failed = {f["joint"] for f in failure_timeline(rec)}
    names = rec.scenario.robot.joint_names
    return [i for i, j in enumerate(names) if j not in failed] or list(range(len(names)))


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _finish_stacked(fig: plt.Figure, axes: Sequence[plt.Axes], rec: RunRecord, ylabels: Sequence[str],
                    title: str, path: Path) -> Path:
    """Stacked time-series panels: the stages shaded, a y label each, title and legend on top, saved."""
    for ax, ylabel in zip(axes, ylabels, strict=True):
        _shade(ax, rec)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def joint_figure(recs: Sequence[RunRecord], joint: int, title: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    _shade(ax, recs[0])
    for rec in recs:
        line = ax.plot(rec.time_s, np.rad2deg(rec.position[:, joint]), label=f"measured, {_label(rec)}")[0]
        ax.plot(rec.time_s, np.rad2deg(rec.desired_field("position")[:, joint]), "--", color=line.get_color(),
                lw=0.9, label="desired")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{recs[0].scenario.robot.joint_names[joint]} [deg]")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def ee_figure(recs: Sequence[RunRecord], which: str, title: str, path: Path) -> Path:
    """which: 'position' (x, y, phi and the path), 'velocity' or 'acceleration' (of phi, and |v|)."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    comps = ("x", "y", "phi")
    units = {"position": ("m", "m", "rad"), "velocity": ("m/s", "m/s", "rad/s"),
             "acceleration": ("m/s^2", "m/s^2", "rad/s^2")}[which]
    for rec in recs:
        pose, vel, acc = ee_kinematics(rec)
        data = {"position": pose, "velocity": vel, "acceleration": acc}[which]
        timeline = failure_timeline(rec)
        ref = reference_path(rec, reference_path_time(rec, timeline)) if which == "position" else None
        for i, ax in enumerate(axes):
            line = ax.plot(rec.time_s, data[:, i], lw=1, label=_label(rec))[0]
            if ref is not None:
                ax.plot(rec.time_s, ref[:, i], "--", color=line.get_color(), lw=0.8, label="path reference")
    return _finish_stacked(fig, axes, recs[0], [f"{c} [{u}]" for c, u in zip(comps, units, strict=True)],
                           title, path)


def path_figure(recs: Sequence[RunRecord], title: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 6))
    for rec in recs:
        ax.plot(rec.ee_pose[:, 0], rec.ee_pose[:, 1], lw=1, label=_label(rec))
    rec = recs[0]
    ref = reference_path(rec, np.linspace(0, rec.scenario.trajectory.duration_s, 400))
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=0.8, label="original path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def torque_figure(recs: Sequence[RunRecord], title: str, path: Path) -> Path:
    n = recs[0].n
    fig, axes = plt.subplots(n, 1, figsize=(8, 2 * n), sharex=True)
    names = recs[0].scenario.robot.joint_names
    for rec in recs:
        for i, ax in enumerate(axes):
            ax.plot(rec.time_s, rec.effort[:, i], lw=0.8, label=_label(rec))
    return _finish_stacked(fig, axes, recs[0], [f"{name} [N m]" for name in names], title, path)


def run_figures(recs: Sequence[RunRecord], out_dir: Path) -> list[Path]:
    """The paper-style figure set for one run (or several overlaid) into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rec = recs[0]
    kind = rec.scenario.robot.kind
    failed = ", ".join(f["joint"] for f in failure_timeline(rec)) or "no failure"
    names = rec.scenario.robot.joint_names
    paths: list[Path] = []
    if kind == "serial":
        letters = "abc"
        for letter, (r, j) in zip(letters, enumerate(reduced_joint_indices(rec)[:3]), strict=False):
            paths.append(joint_figure(recs, j, f"Fig. 5({letter}) phi{r + 1}^R = {names[j]}, failure in {failed}",
                                      out_dir / f"fig5{letter}_joint_{names[j]}.png"))
        paths.append(ee_figure(recs, "position", f"Fig. 5(d) end-effector position, failure in {failed}",
                               out_dir / "fig5d_ee_position.png"))
        paths.append(ee_figure(recs, "velocity", f"Fig. 5(e) end-effector velocity, failure in {failed}",
                               out_dir / "fig5e_ee_velocity.png"))
        paths.append(ee_figure(recs, "acceleration", f"Fig. 5(f) end-effector acceleration, failure in {failed}",
                               out_dir / "fig5f_ee_acceleration.png"))
        paths.append(torque_figure(recs, f"Fig. 5(g) applied torques, failure in {failed}",
                                   out_dir / "fig5g_torque.png"))
        paths.append(path_figure(recs, f"End-effector path, failure in {failed}", out_dir / "ee_path.png"))
        if rec.scenario.controller.model_error.inertia >= 0.05 or len(recs) > 1:
            for letter, which in zip("abc", ("position", "velocity", "acceleration"), strict=True):
                paths.append(ee_figure(recs, which, f"Fig. 7({letter}) end-effector {which}, failure in {failed}",
                                       out_dir / f"fig7{letter}_ee_{which}.png"))
    else:
        for letter, j in zip("abcd", range(4), strict=True):
            paths.append(joint_figure(recs, j, f"Fig. 6({letter}) {names[j]}, failures in {failed}",
                                      out_dir / f"fig6{letter}_joint_{names[j]}.png"))
        paths.append(ee_figure(recs, "position", f"Fig. 6(e) end-effector position, failures in {failed}",
                               out_dir / "fig6e_ee_position.png"))
        paths.append(path_figure(recs, f"Fig. 6(f) end-effector path, failures in {failed}",
                                 out_dir / "fig6f_ee_path.png"))
        paths.append(torque_figure(recs, f"Fig. 6(g) applied torques, failures in {failed}",
                                   out_dir / "fig6g_torque.png"))
    return paths
