"""No data lost: ``ft run`` (direct runner) stopped by Ctrl-C finalises its ``run.mcap``.

SIGINT goes to the run's own process group while the loop is writing (the log already holds a
synced chunk and at least 1.5 s passed). Expected: exit code 130, a file with summary and footer whose
every message reads back, through the index (seeking reader) as well as by a forward scan, with the
summary's counts equal to what is in the file, and a log that ``load_run`` reads as an incomplete run.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from mcap.reader import make_reader

from ft_bringup import process_tools
from ft_bringup.bag import bag_info
from ft_bringup.run_record import load_run
from ft_msgs_py import topics as T

# serial_nominal run for 120 s at dt 1 ms (steps 0..120000): about 5 s of loop on a quiet machine, so the
# interrupt comes well before the end (as shipped, 10 s, the loop takes under half a second and the run
# could finish first; serial_paper_gain1 stops safely at 5 s, and since the log is written beside the
# loop its 60 s of stopped steps take about a second)
DURATION = "run.duration_s=120"
FULL_STEPS = 120001
STARTED_BYTES = 64 * 1024  # the writer synced at least once: the loop is running
# A child inherits an ignored SIGINT (a test session started in the background, nohup); Python then
# never raises KeyboardInterrupt. A terminal's Ctrl-C reaches a process with the default disposition,
# so in that case the child first restores Python's handler, then runs the same ``ft`` entry point.
RESTORE_SIGINT = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
                  "from ft_bringup.cli import main; sys.exit(main(sys.argv[1:]))")


def ft_argv(*args: str) -> list[str]:
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        return [sys.executable, "-c", RESTORE_SIGINT, *args]
    return [sys.executable, "-m", "ft_bringup.cli", *args]


def test_ctrl_c_finalises_the_log(tmp_path: Path) -> None:
    out = tmp_path / "run"
    log = out / "run.mcap"
    argv = ft_argv("run", "serial_nominal", "--set", DURATION, "--out", str(out), "--no-figures")
    proc = process_tools.start_process("ft_run", argv)
    try:
        t0 = time.monotonic()
        while proc.running() and time.monotonic() - t0 < 60.0:
            if time.monotonic() - t0 >= 1.5 and log.is_file() and log.stat().st_size >= STARTED_BYTES:
                break
            time.sleep(0.05)
        assert proc.running(), f"ft run ended before the interrupt:\n{proc.output()}"
        assert log.is_file() and log.stat().st_size >= STARTED_BYTES, "the run never started writing"
    finally:
        code = process_tools.stop_process(proc, timeout_s=30.0)  # SIGINT to its group, wait, escalate
    assert code == 130, proc.output()
    assert "interrupted" in proc.output()

    info = bag_info(log)
    assert info["has_footer"] and not info["truncated"] and info["error"] is None, info
    forward = {t["name"]: t["count"] for t in info["topics"]}
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        indexed = sum(1 for _ in reader.iter_messages())
    assert indexed == info["message_count"] == summary.statistics.message_count
    topic_of = {c.id: c.topic for c in summary.channels.values()}
    assert {topic_of[c]: n for c, n in summary.statistics.channel_message_counts.items()} == \
        {k: v for k, v in forward.items() if v}

    rec = load_run(log)
    steps = rec.time_s.shape[0]
    assert not rec.complete and 0 < steps < FULL_STEPS
    # the step being written when the signal came may be cut after any of its messages (its /clock
    # goes first, then /joint_states, ..., /ft/supervisor/mode)
    assert forward[T.JOINT_STATES] == steps
    assert forward[T.CLOCK] in (steps, steps + 1)
    assert forward[T.SUPERVISOR_MODE] in (steps - 1, steps)
    assert (out / "scenario.yaml").is_file()
