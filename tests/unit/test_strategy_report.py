"""The paper report's strategy section: its run plan and its rendering of outcomes."""

from __future__ import annotations

from ft_bringup.strategy_report import BASES, STRATEGY_SETS, limits_plan, strategy_plan, strategy_section
from ft_scenario.scenario import load_scenario


def summary(success: bool, safe_stop: str | None = None, reposition: dict | None = None) -> dict:
    return {"success": success, "safe_stop": safe_stop, "ee_rms_error_after_recovery_m": 0.0039 if success else None,
            "final_ee_error_m": 3e-6 if success else None,
            "recovery": {"failures": [{"task": "position", "stretch": 1.25, "recovery_s": 0.625,
                                       "reposition": reposition}],
                         "torque_limits": {"within": True}}}


def test_every_planned_run_is_a_valid_scenario() -> None:
    plan = strategy_plan([]) + limits_plan({"max_abs_torque_nm": {"phi1": 45.8, "phi2": 27.9, "phi3": 14.7,
                                                                   "phi4": 4.5}}, [])
    assert len(plan) == len(BASES) * len(STRATEGY_SETS) + 2
    for label, name, sets in plan:
        assert load_scenario(name, sets).recovery.strategy in ("failure_point", "reposition")
        assert label.startswith(name)
    limited = load_scenario(plan[-1][1], plan[-1][2])
    assert limited.robot.torque_limits_nm == (91.6, 55.8, 29.4, 9.0)
    assert limits_plan(None, []) == []


def test_section_shows_each_outcome_and_how() -> None:
    rep = {"from_rad": -4.893, "reached_rad": -5.909, "target_rad": -5.905, "time_s_taken": 0.3,
           "coupling_min": 0.80, "skipped_path_s": 0.0}
    runs = {"serial_paper_gain1_paper": summary(False, "recovery impossible: pose: out of reach"),
            "serial_paper_gain1_relaxed": summary(False, "recovery impossible: position: out of reach"),
            "serial_paper_gain1_reposition": summary(True, reposition=rep),
            "serial_paper_gain1_latency20ms_limits": summary(True)}
    text = "\n".join(strategy_section(runs))
    row = next(line for line in text.splitlines() if line.startswith("| serial_paper_gain1 |"))
    assert "refused: recovery impossible: pose: out of reach" in row
    assert "recovers: RMS after recovery 3.9 mm" in row and "in 0.3 s" in row and "coupling min 0.8" in row
    assert "serial_paper_gain2" not in text  # not run: no row
    assert "stretched x1.25 to 0.625 s" in text and "| yes |" in text


def test_a_refusal_is_shortened_to_where_each_task_leaves_the_reach() -> None:
    stop = ("recovery impossible: pose: path point at path time 4.700 s unreachable for the reconfigured robot "
            "(pose task): pose [3.6 1.5 0.66] out of reach: wrist point is 0.42 m beyond the outer reach 2.54 m "
            "(distance 2.96 m from the base offset); position: path point at path time 4.700 s unreachable for "
            "the reconfigured robot (position task): position [3.6 1.5] out of reach: 3.91 m from the base "
            "offset, reachable [0, 3.54] m")
    row = "\n".join(strategy_section({"serial_paper_gain1_paper": summary(False, stop)}))
    assert ("refused: pose out of reach from path time 4.700 s (wrist point is 0.42 m beyond the outer reach "
            "2.54 m); position out of reach from path time 4.700 s (3.91 m from the base offset, reachable "
            "[0, 3.54] m)") in row
