"""``ft animate`` and ``ft report --animate``: frames of the arm drawn from a real (short) failure run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ft_bringup.animation import SIZE_PX, frame_times
from ft_bringup.cli import main
from ft_bringup.paper_media import with_media
from ft_bringup.run_record import load_run
from ft_sim.arm_view import HEALTH_RGBA

SHORT_FAILURE = ["run.duration_s=1.5", "trajectory.duration_s=2.0", "faults.0.time_s=0.4", "detection.latency_s=0.05"]


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("anim")
    args = ["run", "serial_paper_gain1", "--out", str(out), "--no-figures", "--quiet"]
    assert main([*args, *(x for s in SHORT_FAILURE for x in ("--set", s))]) == 0
    return out / "run.mcap"


def _colour_pixels(frame: Image.Image, rgba: tuple[float, ...]) -> int:
    """Pixels of ``rgba`` (to 12 levels) inside the arm's axes (the legend, outside it, has every colour)."""
    w, h = frame.size
    arm = np.asarray(frame.convert("RGB"))[int(0.12 * h):int(0.68 * h), int(0.08 * w):int(0.68 * w)].astype(int)
    target = np.array(rgba[:3]) * 255
    return int(np.sum(np.all(np.abs(arm - target) <= 12, axis=2)))


def test_gif_shows_the_arm_fail_brake_and_lock(log: Path, tmp_path: Path) -> None:
    gif = tmp_path / "a.gif"
    assert main(["animate", str(log), "-o", str(gif)]) == 0
    plan = frame_times(load_run(log))
    # coarse frames, and slow motion (25 ms) from 0.1 s before the failure to 0.3 s after its recovery
    assert plan.slow.any() and np.allclose(np.diff(plan.times[plan.slow]), 0.025)
    assert plan.times[plan.slow][0] == pytest.approx(0.3) and plan.times[-1] == pytest.approx(1.5)
    with Image.open(gif) as im:
        assert im.size == SIZE_PX and im.n_frames == len(plan.times)
        frames = []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(im.convert("RGB"))
    locked = [_colour_pixels(f, HEALTH_RGBA[3]) for f in frames]
    failed_joint = [_colour_pixels(f, HEALTH_RGBA[2]) for f in frames]
    t = plan.times
    assert max(locked[i] for i in np.flatnonzero(t < 0.4)) <= 5  # nothing locked before (a few antialiased pixels)
    assert locked[-1] > 30  # phi3 locked at the end
    # the red of a failed joint grows while phi3 drifts free (the failure's cross is red from the start)
    assert max(failed_joint[i] for i in np.flatnonzero((t > 0.4) & (t < 0.45))) > failed_joint[0] + 30
    assert not np.array_equal(np.asarray(frames[0]), np.asarray(frames[-1]))


def test_mp4_and_report_animate_and_bad_output(log: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    import imageio_ffmpeg  # noqa: PLC0415

    mp4 = tmp_path / "a.mp4"
    assert main(["animate", str(log), "-o", str(mp4), "--width", "320"]) == 0
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    count = sum(1 for _ in reader)
    assert tuple(meta["size"]) == (320, 240) and count == len(frame_times(load_run(log)).times) + 20
    assert main(["report", str(log), "--out", str(tmp_path / "r"), "--no-figures", "--animate"]) == 0
    assert (tmp_path / "r" / "animation.gif").stat().st_size > 10_000
    capsys.readouterr()
    assert main(["animate", str(log), "-o", str(tmp_path / "a.avi")]) == 2
    assert "a.avi: the output must end in .gif or .mp4" in capsys.readouterr().err


def test_media_goes_before_any_number() -> None:
    report = "# Title\n\nRunner: direct. Total wall time 12.0 s.\n| claim |\n"
    out = with_media(report, "## The arm\n![a](animations/a.gif)\n")
    assert out.index("animations/a.gif") < out.index("12.0") and out.startswith("# Title\n")
