"""``RateWatch``: achieved rate, lag and overruns of a paced graph from (sim time, wall time) pairs."""

from __future__ import annotations

import math

from ft_bringup.rate_watch import RateWatch


def _feed(watch: RateWatch, slowdown: float, sim_from: float, sim_to: float, wall_from: float) -> float:
    """Sim time reported every 100 steps, the graph ``slowdown`` x slower than real time; returns the wall end."""
    steps = round((sim_to - sim_from) / watch.dt_s)
    for k in range(0, steps + 1, 100):
        watch.update(sim_from + k * watch.dt_s, wall_from + k * watch.dt_s * slowdown)
    return wall_from + steps * watch.dt_s * slowdown


def test_real_time_has_no_overrun_and_no_warning() -> None:
    w = RateWatch(0.001)
    _feed(w, 1.0, 2.0, 6.0, 100.0)  # start-up (the first 2 s of sim time before the monitor saw one) excluded
    assert math.isclose(w.rate_steps_s, 1000.0) and abs(w.behind_s) < 1e-9
    assert (w.overruns, w.windows) == (0, 8) and w.warning() is None
    assert "rate  1000 steps/s (target 1000)" in w.line() and "overruns 0/8" in w.line()


def test_half_real_time_overruns_and_warns_once() -> None:
    w = RateWatch(0.001, hint="--processes composed")
    wall = _feed(w, 1.0, 0.0, 1.0, 0.0)
    _feed(w, 2.0, 1.0, 3.0, wall)  # then half real time for 2 s of sim time: 2 s behind
    assert (w.overruns, w.windows) == (4, 6)
    assert math.isclose(w.behind_s, 2.0) and math.isclose(w.window_rate, 500.0)
    assert math.isclose(w.rate_steps_s, 3000 / 5.0)
    first = w.warning()
    assert first is not None and "below real time" in first and w.warning() is None
    assert first.endswith("(try --processes composed)")


def test_pace_two_targets_two_thousand_steps() -> None:
    w = RateWatch(0.001, pace=2.0)
    _feed(w, 0.5, 0.0, 2.0, 0.0)  # 2 x real time, as asked
    assert math.isclose(w.target_steps_s, 2000.0) and math.isclose(w.rate_steps_s, 2000.0)
    assert w.overruns == 0 and w.warning() is None
