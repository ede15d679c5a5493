"""The paper report's pictures: an animation per paper case, the failing run (the paper's 200 ms
detection) beside the recovering one (20 ms), and their figures side by side, all linked.

``write_paper_media(out, summaries)`` draws ``OUT/animations/<run>.gif`` and returns the Markdown that
``ft run paper`` puts at the top of ``paper_report.md``, before any number.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

#: (title, the paper's run, its 20 ms-detection variant or None)
PAPER_CASES = (
    ("Fig. 5: serial 4R arm, phi3 fails, gain set I", "serial_paper_gain1", "serial_paper_gain1_latency20ms"),
    ("Fig. 5: serial 4R arm, gain set II", "serial_paper_gain2", "serial_paper_gain2_latency20ms"),
    ("Fig. 7: serial arm, 5 % CoM and 10 % inertia model error", "serial_model_error_large",
     "serial_model_error_large_latency20ms"),
    ("Fig. 6: five-bar, leg2_phi2 then leg1_phi2 fail", "parallel_paper", None),
)
#: The runs that get their own figures besides the shipped scenarios (the recovering variants).
RECOVERING_VARIANTS = frozenset(fast for _, _, fast in PAPER_CASES if fast)
#: Per robot kind, the figures shown side by side (file names in a run's figures/).
SIDE_BY_SIDE = {"serial": ("ee_path.png", "fig5d_ee_position.png", "fig5c_joint_phi4.png", "fig5g_torque.png"),
                "fivebar": ("fig6f_ee_path.png", "fig6e_ee_position.png", "fig6g_torque.png")}


def _verdict(summary: dict[str, Any]) -> str:
    if summary.get("safe_stop"):
        return "fails: safe stop"
    return "recovers" if summary.get("success") else "does not meet the success criterion"


def write_paper_media(out: Path, summaries: dict[str, dict[str, Any]],
                      progress: Callable[[str], None] | None = None) -> str:
    """Animations of the paper cases into ``out/animations``; the report's Markdown section."""
    from ft_bringup.animation import write_animation  # noqa: PLC0415
    from ft_bringup.run_record import load_run  # noqa: PLC0415

    lines = ["## The arm, failing and recovering", "",
             "Each animation is drawn from the run's log (`ft animate`): the arm with its joints coloured by "
             "actuator health (green healthy, red failed, grey-blue locked, a dark halo while braked), the "
             "end-effector path (blue) against the original path (dashed), and below the distance from the path "
             "with stages I (drift), II (emergency) and III (recovery) shaded. Slow motion around each failure.",
             "", "| case | with the paper's 200 ms detection | with 20 ms detection |", "|---|---|---|"]
    for title, slow, fast in PAPER_CASES:
        cells = []
        for label in (slow, fast):
            if label is None or label not in summaries:
                cells.append("(not run)" if label else "")
                continue
            if progress is not None:
                progress(label)
            gif = write_animation(load_run(out / label / "run.mcap"), out / "animations" / f"{label}.gif")
            rel = gif.relative_to(out).as_posix()
            cells.append(f"![{label}]({rel})<br>**{_verdict(summaries[label])}** - [{label}]({label}/) "
                         f"([figures]({label}/figures/))")
        lines.append(f"| {title} | {cells[0]} | {cells[1]} |")
    lines += ["", "## Figures: failing beside recovering", ""]
    for title, slow, fast in PAPER_CASES:
        runs = [r for r in (slow, fast) if r in summaries and (out / r / "figures").is_dir()]
        if not runs:
            continue
        kind = "fivebar" if slow.startswith("parallel") else "serial"
        lines += [f"### {title}", "", "| " + " | ".join(f"[{r}]({r}/figures/): {_verdict(summaries[r])}"
                                                          for r in runs) + " |",
                  "|" + "---|" * len(runs)]
        for name in SIDE_BY_SIDE[kind]:
            if all((out / r / "figures" / name).is_file() for r in runs):
                lines.append("| " + " | ".join(f"![{r} {name}]({r}/figures/{name})" for r in runs) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def with_media(report_md: str, media_md: str) -> str:
    """The report with ``media_md`` right under its title (before the first number)."""
    title, _, rest = report_md.partition("\n")
    return f"{title}\n\n{media_md}\n{rest.lstrip(chr(10))}"
