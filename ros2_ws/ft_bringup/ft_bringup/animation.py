"""``ft animate LOG -o FILE.gif|.mp4``: the arm over time, drawn from a run log.

Each frame shows the arm as ``ft_sim.arm_view`` builds it for the markers (links, joints coloured by
the true actuator health, brake halos, the end-effector path so far and the planner's reference),
the original path (dashed), where each failure began (a red cross), a clock with the stage, and below
a strip of the end-effector deviation from the original path with stages I-III shaded (the colours of
the figures) and a cursor. Frames are spaced ``coarse_s`` of sim time, and ``fine_s`` from just
before each failure to just after its recovery (slow motion, said in the clock), so a 10 s run with a
failure is about 80 frames. GIF through Pillow; MP4 through imageio-ffmpeg (its own ffmpeg binary).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from PIL import Image  # noqa: E402

from ft_bringup.figures import STAGE_COLOURS  # noqa: E402
from ft_bringup.run_record import RunLogError, RunRecord, load_run  # noqa: E402
from ft_bringup.summary import failure_timeline, reference_path, reference_path_time  # noqa: E402
from ft_msgs_py import topics as T  # noqa: E402
from ft_msgs_py.codes import Stage  # noqa: E402
from ft_sim.arm_view import (  # noqa: E402
    BRAKE_RGBA,
    HEALTH_NAMES,
    HEALTH_RGBA,
    LINK_RGBA,
    REFERENCE_RGBA,
    TRAIL_RGBA,
    ArmFrame,
    ArmViewCore,
)

FPS = 10
COARSE_S = 0.25  # sim time between frames away from a failure [s]
FINE_S = 0.025  # ... from FINE_BEFORE_S before a failure to FINE_AFTER_S after its recovery [s]
FINE_BEFORE_S, FINE_AFTER_S = 0.1, 0.3
SIZE_PX = (640, 480)
DPI = 80


class AnimationError(ValueError):
    """Bad output path or a missing encoder: one line for the CLI."""


@dataclass
class AnimationPlan:
    """The sim times [s] of the frames and whether each is in slow motion."""

    times: np.ndarray
    slow: np.ndarray


def frame_times(rec: RunRecord, coarse_s: float = COARSE_S, fine_s: float = FINE_S) -> AnimationPlan:
    """Coarse frames over the run, fine ones around each failure (onset to recovery end or safe stop)."""
    end = float(rec.time_s[-1])
    windows = []
    stop = next((e["time_s"] for e in rec.events if e.get("event") == "SAFE_STOP"), None)
    for f in failure_timeline(rec):
        close = f["recovery_end"] or f["emergency_end"] or f["detected"]
        if stop is not None and stop >= f["failure"]:
            close = min(close, stop) if close is not None else stop
        windows.append((f["failure"] - FINE_BEFORE_S, (close or f["detected"]) + FINE_AFTER_S))
    times: list[float] = []
    slow: list[bool] = []
    t = 0.0
    while t <= end + 1e-9:
        inside = any(a <= t < b for a, b in windows)
        times.append(t)
        slow.append(inside)
        t = round(t + (fine_s if inside else coarse_s), 9)
        nxt = min((a for a, _ in windows if a > times[-1]), default=None)
        if not inside and nxt is not None and t > nxt:
            t = nxt
    if times[-1] < end:
        times.append(end)
        slow.append(False)
    return AnimationPlan(np.array(times), np.array(slow))


def truth_health(rec: RunRecord) -> np.ndarray:
    """The true actuator health (``/ft/fault_truth``) per step, (steps, n) ``ActuatorHealth`` codes,
    read from the log (healthy where a step has no truth message)."""
    from ft_bringup import log_arrays as la  # noqa: PLC0415
    from ft_bringup.bag.fast_scan import scan_payloads  # noqa: PLC0415

    decoded = la.decode(scan_payloads(rec.path).by_topic(T.FAULT_TRUTH), la.walk_float64_multiarray,
                        {"data": 1 + rec.n})
    rows = decoded.values["data"]
    out = np.zeros((len(rec.time_s), rec.n), dtype=int)
    ok = np.isfinite(rows).all(axis=1)
    steps = rows[ok, 0].astype(int)
    keep = (steps >= 0) & (steps < len(out))
    out[steps[keep]] = rows[ok][keep, 1:].astype(int)
    return out


def display_stages(rec: RunRecord) -> np.ndarray:
    """The stage per step as the figures shade it: the supervisor's, with stage I (drift, known only
    in hindsight) from the failure onset to its detection."""
    stage = np.nan_to_num(rec.mode_field("stage")[:, 0], nan=0.0).astype(int)
    for f in failure_timeline(rec):
        stage[(rec.time_s >= f["failure"]) & (rec.time_s < f["detected"])] = int(Stage.DRIFT)
    return stage


def _outcome(rec: RunRecord) -> str:
    stop = next((e for e in rec.events if e.get("event") == "SAFE_STOP"), None)
    if stop is not None:
        return f"safe stop at {stop['time_s']:.2f} s"
    timeline = failure_timeline(rec)
    if timeline and all(f["recovery_end"] is not None for f in timeline):
        return "recovers onto the path"
    return "no failure" if not timeline else "does not finish its recovery"


class _Drawing:
    """The figure and the artists a frame updates."""

    def __init__(self, rec: RunRecord, view: ArmViewCore, frames: list[ArmFrame], deviation_mm: np.ndarray,
                 original: np.ndarray, size_px: tuple[int, int]) -> None:
        w, h = size_px
        self.fig = plt.figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        ax = self.fig.add_axes((0.08, 0.32, 0.60, 0.56))
        strip = self.fig.add_axes((0.08, 0.08, 0.89, 0.14))
        name = rec.scenario.name or rec.path.parent.name
        latency = rec.scenario.detection.latency_s
        self.fig.text(0.5, 0.975, f"{name}: {_outcome(rec)}", ha="center", va="top", fontsize=12,
                      fontweight="bold")
        self.fig.text(0.5, 0.925, f"{rec.scenario.robot.kind} arm, failure detected "
                      f"{latency * 1e3:.0f} ms after it begins", ha="center", va="top", fontsize=9)
        pts = np.concatenate([np.concatenate([f.segments.reshape(-1, 2) for f in frames]), original[:, :2]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.06 * float(np.max(hi - lo))
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]", fontsize=8, labelpad=1)
        ax.set_ylabel("y [m]", fontsize=8, labelpad=1)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
        ax.plot(original[:, 0], original[:, 1], "--", color="0.55", lw=1.2, label="original path")
        dynamic = {"animated": True}
        self.reference = ax.plot([], [], color=REFERENCE_RGBA, lw=1.2, label="reference (planner)", **dynamic)[0]
        self.trail = ax.plot([], [], color=TRAIL_RGBA, lw=2.2, label="end effector", **dynamic)[0]
        self.links = LineCollection([], colors=[LINK_RGBA], linewidths=5, capstyle="round", zorder=3, **dynamic)
        ax.add_collection(self.links)
        self.brakes = ax.scatter([], [], s=420, color=BRAKE_RGBA, zorder=4, linewidths=0, **dynamic)
        self.joints = ax.scatter([], [], s=110, zorder=5, edgecolors="white", linewidths=1.0, **dynamic)
        base = frames[0].bases
        ax.scatter(base[:, 0], base[:, 1], marker="s", s=160, color="0.45", zorder=2)
        failures = failure_timeline(rec)
        for f in failures:
            k = min(int(round(f["failure"] / rec.dt_s)), len(rec.time_s) - 1)
            x, y = rec.ee_pose[k, :2]
            ax.plot([x], [y], marker="X", color=HEALTH_RGBA[2], ms=11, mec="white", zorder=6)
        if failures:  # named beside the legend, where the arm cannot cover them
            self.fig.text(0.715, 0.345, "\n".join(f"X {f['joint']} fails at {f['failure']:.2f} s" for f in failures),
                          va="top", ha="left", fontsize=8, color=HEALTH_RGBA[2], fontweight="bold")
        # the right column: clock and stage, then the legend
        self.clock = self.fig.text(0.71, 0.86, "", va="top", ha="left", fontsize=11, family="monospace",
                                   bbox={"fc": "white", "ec": "0.7", "pad": 4}, **dynamic)
        handles = [self.trail, self.reference, ax.lines[0]]
        handles += [ax.scatter([], [], s=60, color=HEALTH_RGBA[h], label=f"joint {HEALTH_NAMES[h]}")
                    for h in (0, 2, 3)]
        handles.append(ax.scatter([], [], s=160, color=BRAKE_RGBA, label="brake on"))
        self.fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.70, 0.67), fontsize=8,
                        frameon=False, handlelength=1.8)
        self.ax = ax
        self.strip = strip
        # the strip: deviation from the original path, stages shaded
        for f in failure_timeline(rec):
            for a, b, colour, label in STAGE_COLOURS:
                if f[a] is not None and f[b] is not None:
                    strip.axvspan(f[a], f[b], color=colour, alpha=0.8, lw=0)
                    if f[b] - f[a] >= 0.04 * float(rec.time_s[-1]):  # a label only where it fits
                        strip.text(0.5 * (f[a] + f[b]), 1.0, label, transform=strip.get_xaxis_transform(),
                                   ha="center", va="bottom", fontsize=7)
        strip.plot(rec.time_s, deviation_mm, color=TRAIL_RGBA, lw=1.2)
        strip.set_xlim(0, float(rec.time_s[-1]))
        top = float(np.nanmax(deviation_mm)) if np.isfinite(deviation_mm).any() else 1.0
        strip.set_ylim(0, max(top * 1.15, 1.0))
        strip.set_ylabel("EE off\npath [mm]", fontsize=7, labelpad=1)
        strip.set_xlabel("time [s]   (shaded: I drift, II emergency, III recovery)", fontsize=7, labelpad=1)
        strip.tick_params(labelsize=7)
        strip.grid(alpha=0.25)
        self.cursor = strip.axvline(0.0, color="k", lw=1.4, **dynamic)
        self.fig.canvas.draw()
        self.background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def draw(self, frame: ArmFrame, trail: np.ndarray, reference: np.ndarray, slow: bool,
             speed: float) -> Image.Image:
        self.links.set_segments(list(frame.segments))
        self.joints.set_offsets(frame.joints)
        self.joints.set_facecolors([HEALTH_RGBA[h] for h in frame.health])
        braked = frame.joints[np.asarray(frame.brake, dtype=bool)]
        self.brakes.set_offsets(braked if len(braked) else np.zeros((0, 2)))
        self.trail.set_data(trail[:, 0], trail[:, 1])
        self.reference.set_data(reference[:, 0], reference[:, 1])
        pace = f"slow motion x{speed:.2g}" if slow else f"{speed:.2g} x real time"
        stage = frame.text.split(" | ")[1].replace("stage: ", "")
        self.clock.set_text(f"t = {frame.time_s:6.3f} s\n{pace}\n\nstage:\n{stage}")
        self.clock.get_bbox_patch().set_edgecolor(HEALTH_RGBA[2] if frame.stage in (1, 2, 5) else "0.7")
        self.cursor.set_xdata([frame.time_s, frame.time_s])
        canvas = self.fig.canvas
        canvas.restore_region(self.background)  # the static parts, drawn once
        for artist in (self.reference, self.trail, self.links, self.brakes, self.joints):
            self.ax.draw_artist(artist)
        self.strip.draw_artist(self.cursor)
        self.fig.draw_artist(self.clock)
        return Image.fromarray(np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy())


def render_frames(rec: RunRecord, plan: AnimationPlan, fps: int = FPS,
                  size_px: tuple[int, int] = SIZE_PX) -> list[Image.Image]:
    """The animation's frames as RGB images."""
    view = ArmViewCore(rec.scenario.robot, rec.dt_s, rate_hz=1.0 / max(rec.dt_s, 1e-9))
    steps = [min(int(round(t / rec.dt_s)), len(rec.time_s) - 1) for t in plan.times]
    health = truth_health(rec)
    stages = display_stages(rec)
    brake = np.nan_to_num(rec.mode_field("brake")) > 0.5
    desired_xy = rec.desired_field("ee_pose")[:, :2]
    frames = []
    for k in steps:
        prev = max(k - 1, 0)
        frames.append(view.frame(k, rec.position[k], health[k],
                                 brake[prev] if k > 0 else np.zeros(rec.n, bool), int(stages[k]),
                                 desired_xy[k] if k > 0 else None))
    timeline = failure_timeline(rec)
    ref = reference_path(rec, reference_path_time(rec, timeline))
    deviation_mm = 1e3 * np.linalg.norm(rec.ee_pose[:, :2] - ref[:, :2], axis=1)
    original = reference_path(rec, np.linspace(0, rec.scenario.trajectory.duration_s, 300))
    drawing = _Drawing(rec, view, frames, deviation_mm, original, size_px)
    images = []
    try:
        dts = np.diff(plan.times, append=plan.times[-1] + COARSE_S)
        for frame, k, slow, dt in zip(frames, steps, plan.slow, dts, strict=True):
            # the paths at full resolution (every step up to this one), not only at the frames
            images.append(drawing.draw(frame, rec.ee_pose[:k + 1:5, :2], desired_xy[1:k + 1:5], bool(slow),
                                       float(dt) * fps))
    finally:
        plt.close(drawing.fig)
    return images


def write_animation(rec: RunRecord, out: str | Path, fps: int = FPS, size_px: tuple[int, int] = SIZE_PX) -> Path:
    """Render ``rec`` into ``out`` (.gif or .mp4); returns the path."""
    path = Path(out)
    kind = path.suffix.lower()
    if kind not in (".gif", ".mp4"):
        raise AnimationError(f"{path}: the output must end in .gif or .mp4 (got {path.suffix or 'no suffix'!r})")
    if kind == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: PLC0415
        except ImportError:
            raise AnimationError(f"{path}: MP4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
                                 "write a .gif instead") from None
    images = render_frames(rec, frame_times(rec), fps, size_px)
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == ".gif":
        palette = images[len(images) // 2].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
        frames = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
        durations = [1000 // fps] * len(frames)
        durations[-1] = 2000  # hold the end
        frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0, optimize=True)
    else:
        w, h = images[0].size
        writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=fps, macro_block_size=8, quality=7,
                                             ffmpeg_log_level="error")
        writer.send(None)
        for im in images + [images[-1]] * (2 * fps):
            writer.send(np.ascontiguousarray(np.asarray(im)).tobytes())
        writer.close()
    return path


def add_animate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="a run.mcap written by ft run")
    p.add_argument("-o", "--output", required=True, help="FILE.gif or FILE.mp4")
    p.add_argument("--fps", type=int, default=FPS, help=f"frames per second of the animation (default {FPS})")
    p.add_argument("--width", type=int, default=SIZE_PX[0], help=f"width in pixels (default {SIZE_PX[0]})")


def run_animate(args: argparse.Namespace) -> int:
    if not 1 <= args.fps <= 60:
        raise AnimationError(f"--fps: expected 1 to 60, got {args.fps}")
    if not 200 <= args.width <= 2000:
        raise AnimationError(f"--width: expected 200 to 2000 pixels, got {args.width}")
    try:
        rec = load_run(args.log)
    except RunLogError as exc:
        raise AnimationError(str(exc)) from None
    height = 2 * math.ceil(args.width * SIZE_PX[1] / SIZE_PX[0] / 2)
    path = write_animation(rec, args.output, args.fps, (2 * (args.width // 2), height))
    print(f"wrote {path}")
    return 0
