"""Soak (issue 14): graph runs (``ft run --runner graph``, separate processes) in which a random node
is killed (SIGKILL or SIGTERM) or stopped for 3 s (SIGSTOP, SIGCONT) at a random moment of the run.
Every run must end within ``END_BOUND_S`` of the disturbance (``RUN_BOUND_S`` in all) with an exit
code of the table, a finalized log or one ``ft recover`` repairs, and no process left behind.

The default suite runs 2 on a 2 s path; ``FT_SOAK=full`` (``make soak-full``) runs 50 on a 3 s path, and
``FT_SOAK_SEED`` fixes the random choices (default: a new seed, printed).
"""

from __future__ import annotations

import json
import os
import random
import signal
import sys
import time
from pathlib import Path

import pytest

from ft_bringup import exit_codes, orphans, process_tools
from ft_bringup.bag import bag_info
from ft_bringup.bag.tools import recover

pytestmark = pytest.mark.graph

FULL = os.environ.get("FT_SOAK") == "full"
RUNS = 50 if FULL else 2
#: Bound after the disturbance: peer timeout (1 s) + stopping (each node's flush <= 4 s, the recorder's
#: drain, escalation to SIGTERM after 10 s and SIGKILL after 3 more) on a loaded 2-core machine.
END_BOUND_S = 45.0
#: The path [s]: 2,000 or 3,000 steps (5 to 10 s separate on a loaded machine); the disturbance comes
#: within the path's duration of wall time after the graph is ready, so inside the run
PATH_S = 3.0 if FULL else 2.0
RUN_BOUND_S = 150.0  # start-up (<= 60 s) + the 3 s path + END_BOUND_S
NODES = {"ft_simulator": "ft_simulator_node", "ft_controller": "ft_controller_node",
         "ft_supervisor": "ft_supervisor_node", "ft_planner": "ft_planner_node", "ft_recorder": "ft_recorder_node"}
ACTIONS = ("SIGKILL", "SIGTERM", "SIGSTOP")
SEED = int(os.environ.get("FT_SOAK_SEED", str(random.SystemRandom().randrange(10**6))))


def _children(pid: int) -> dict[str, int]:
    """Node name -> pid of the children of ``pid`` (by their command line)."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if int(stat[stat.rindex(")") + 2:].split()[1]) != pid:
            continue
        for node, entry in NODES.items():
            if entry in cmd or f"{node}_node" in cmd:
                out[node] = int(d.name)
    return out


def one_run(tmp: Path, rng: random.Random, index: int) -> dict[str, object]:
    node, action = rng.choice(list(NODES)), rng.choice(ACTIONS)
    delay = rng.uniform(0.0, PATH_S)
    out = tmp / f"run{index}"
    argv = [sys.executable, "-m", "ft_bringup.cli", "run", "serial_nominal", "--runner", "graph",
            "--set", f"trajectory.duration_s={PATH_S}", "--out", str(out), "--no-figures", "--quiet"]
    p = process_tools.start_process("ft", argv)
    t0 = time.monotonic()
    kids: dict[str, int] = {}
    hit_at = None
    try:
        while p.running() and time.monotonic() - t0 < 90.0:
            if any("all nodes ready" in line for line in list(p.lines)):
                break
            time.sleep(0.05)
        kids = _children(p.pid)
        started = {n: orphans.start_time(k) for n, k in kids.items()}
        time.sleep(delay)
        if node in kids and orphans.alive(kids[node], started[node]):
            hit_at = time.monotonic()
            if action == "SIGSTOP":
                os.kill(kids[node], signal.SIGSTOP)
                time.sleep(3.0)
                os.kill(kids[node], signal.SIGCONT)
            else:
                os.kill(kids[node], getattr(signal, action))
        try:
            p.popen.wait(timeout=max(1.0, RUN_BOUND_S - (time.monotonic() - t0)))
        except Exception:  # noqa: BLE001 -- the bound is asserted below
            pass
        ended = time.monotonic()
    finally:
        code = process_tools.stop_process(p, timeout_s=1.0)
    time.sleep(0.5)
    left = [n for n, k in kids.items() if orphans.alive(k, started.get(n))]
    for n in left:
        os.kill(kids[n], signal.SIGKILL)
    log = out / "run.mcap"
    state = "missing"
    if log.exists():
        info = bag_info(log)
        if info["has_footer"] and not info["truncated"]:
            state = "finalized"
        else:
            fixed = recover(log, out / "recovered.mcap", force=True)
            state = "recoverable" if fixed["messages"] > 0 else "empty"
    return {"run": index, "node": node, "action": action, "delay_s": round(delay, 2), "hit": hit_at is not None,
            "code": code, "wall_s": round(ended - t0, 1),
            "after_hit_s": None if hit_at is None else round(ended - hit_at, 1), "log": state, "left": left,
            "output": p.tail(8)}


def test_soak_random_node_failures(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    results = []
    for i in range(RUNS):
        r = one_run(tmp_path, rng, i)
        results.append(r)
        print(json.dumps({k: v for k, v in r.items() if k != "output"}), file=sys.stderr, flush=True)
    print(f"soak: seed {SEED}, {RUNS} runs", file=sys.stderr)
    (tmp_path / "soak.json").write_text(json.dumps(results, indent=1))
    bad = [r for r in results
           if r["code"] not in exit_codes.TABLE or r["left"] or r["log"] not in ("finalized", "recoverable")
           or r["wall_s"] > RUN_BOUND_S or (r["after_hit_s"] is not None and r["after_hit_s"] > END_BOUND_S)]
    assert not bad, f"seed {SEED}: " + json.dumps(bad, indent=1)
