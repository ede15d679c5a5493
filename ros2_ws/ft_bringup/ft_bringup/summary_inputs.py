"""What a run's summary needs beyond its messages, carried in its log so that ``ft report`` needs no
simulation: the original path at the path times the summary compares with, and the fault-free twin's
applied torque over the failures' stages I and II (the internal shock).

Both are computed once, when the run ends, from the run's record (``compute``): the direct runner
from its arrays before it closes its log, the graph's recorder from the log it has written so far
(``ft_bringup.recorder_node``). They travel as one MCAP attachment (``ATTACHMENT_NAME``, an ``.npz``
of the arrays below; docs/DECISIONS.md, "The summary's inputs in the log"). A summary takes them
only where they cover its run exactly (the same path times, the same shock window); anything else,
an old log without them included, is computed as before (planner, ``twin_cache``).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ft_bringup.run_record import RunRecord
    from ft_scenario.model import Scenario

ATTACHMENT_NAME = "ft_summary_inputs.npz"
MEDIA_TYPE = "application/x-npz"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class SummaryInputs:
    """path_time_s: the distinct path times tau the summary compares with [s], sorted; path_pose:
    (x, y [m], phi [rad]) of the original path at each (world frame); twin_rows: rows of the
    fault-free twin's effort (0: no failure, none kept); twin_steps: the steps of the shock window;
    twin_effort: the twin's applied torque at those steps [N m], one column per joint;
    scenario_sha256: ``Scenario.sha256()`` of the scenario they were computed for."""

    path_time_s: np.ndarray
    path_pose: np.ndarray
    twin_rows: int
    twin_steps: np.ndarray
    twin_effort: np.ndarray
    scenario_sha256: str = ""

    def for_scenario(self, scenario: Scenario) -> bool:
        """Whether these inputs were computed for ``scenario``."""
        return self.scenario_sha256 == scenario.sha256()

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez(buf, format_version=np.array(FORMAT_VERSION), path_time_s=self.path_time_s,
                            path_pose=self.path_pose, twin_rows=np.array(self.twin_rows),
                            twin_steps=self.twin_steps, twin_effort=self.twin_effort,
                            scenario_sha256=np.array(self.scenario_sha256))
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> SummaryInputs:
        """Raises ValueError on anything but what ``to_bytes`` writes."""
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                if int(z["format_version"]) != FORMAT_VERSION:
                    raise ValueError(f"format version {int(z['format_version'])}, expected {FORMAT_VERSION}")
                out = cls(z["path_time_s"], z["path_pose"], int(z["twin_rows"]), z["twin_steps"], z["twin_effort"],
                          str(z["scenario_sha256"]))
        except (OSError, KeyError, EOFError, TypeError, zipfile.BadZipFile) as exc:
            raise ValueError(f"unreadable ({type(exc).__name__}: {exc})") from None
        m, r = out.path_time_s.shape[:1], out.twin_steps.shape[:1]
        if (out.path_time_s.ndim != 1 or out.path_pose.shape != (*m, 3) or out.twin_steps.ndim != 1
                or out.twin_effort.ndim != 2 or out.twin_effort.shape[:1] != r
                or out.twin_steps.dtype.kind not in "iu" or out.twin_rows < 0):
            raise ValueError("arrays of the wrong shape")
        return out

    def reference_path(self, tau: np.ndarray) -> np.ndarray | None:
        """Path pose at each path time of ``tau``, or None if these inputs were made for other times."""
        times, where = np.unique(tau, return_inverse=True)
        if not np.array_equal(times, self.path_time_s):
            return None
        return self.path_pose[where.reshape(-1)]

    def twin_effort_at(self, steps: np.ndarray) -> np.ndarray | None:
        """The twin's effort at ``steps`` (sorted), or None if these inputs hold other steps."""
        if not np.array_equal(steps, self.twin_steps):
            return None
        return self.twin_effort



def shock_window(time_s: np.ndarray, timeline: list[dict[str, Any]], rows: int) -> np.ndarray:
    """Steps 0 .. rows - 1 inside a failure's stages I and II (failure to emergency end, or to the end
    of the run if the emergency never ended): where the internal shock is taken."""
    window = np.zeros(rows, dtype=bool)
    t = time_s[:rows]
    for f in timeline:
        end = f["emergency_end"] if f["emergency_end"] is not None else time_s[-1]
        window |= (t >= f["failure"]) & (t <= end)
    return window


@dataclass(frozen=True)
class PlannedPoses:
    """The distinct path times of a run's desired rows that carry one (finite path time and pose),
    sorted [s], and the pose of the last such row at each (x, y [m], phi [rad]; shape (m, 3))."""

    times: np.ndarray
    poses: np.ndarray


def path_poses(scenario: Scenario, times: np.ndarray, planned: PlannedPoses | None = None) -> np.ndarray:
    """The original path's pose at each of ``times`` (the planner's ``path``), shape (len, 3); a time
    in ``planned`` (``planned_poses``: what the planner computed during the run, the same ``path``)
    is taken from there, and the planner is built only for the others."""
    values = np.asarray(times, dtype=float).reshape(-1)
    out = np.empty((values.size, 3))
    found = np.zeros(values.size, dtype=bool)
    if planned is not None and planned.times.size:
        at = np.minimum(np.searchsorted(planned.times, values), planned.times.size - 1)
        found = planned.times[at] == values  # a NaN is never found
        out[found] = planned.poses[at[found]]
    if not found.all():
        from ft_supervisor.planner_core import build_planner_core  # noqa: PLC0415 -- Pinocchio only when computed

        planner = build_planner_core(scenario)
        for i in np.flatnonzero(~found).tolist():
            out[i] = planner.path(float(values[i]))[0]
    return out


def planned_poses(rec: RunRecord) -> PlannedPoses:
    """Path time -> path pose of the run's desired rows that carry one (finite path time and pose);
    of rows with the same path time, the last one's pose."""
    if rec.desired is None:
        return PlannedPoses(np.zeros(0), np.zeros((0, 3)))
    path_time = rec.desired_field("path_time_s")[:, 0]
    pose = rec.desired_field("ee_pose")
    ok = np.isfinite(path_time) & np.isfinite(pose).all(axis=1)
    times, pose = path_time[ok], pose[ok]
    # np.unique's first index (a stable sort) of each time in the reversed rows: its last row
    distinct, first_reversed = np.unique(times[::-1], return_index=True)
    return PlannedPoses(distinct, pose[times.size - 1 - first_reversed])


def compute(rec: RunRecord, timeline: list[dict[str, Any]], tau: np.ndarray) -> SummaryInputs:
    """The inputs of ``rec``'s summary, given its failure timeline and reference path times
    (``ft_bringup.summary``): the planner's path at each distinct time, and, with failures, the
    fault-free twin (``twin_cache``) at the steps of the shock window."""
    times = np.unique(tau)
    n = rec.effort.shape[1]
    steps, effort, rows = np.zeros(0, dtype=np.int64), np.zeros((0, n)), 0
    if timeline:
        from ft_bringup.twin_cache import twin_effort  # noqa: PLC0415 -- the direct runner, when needed

        twin = twin_effort(rec.scenario)
        rows = int(twin.shape[0])
        steps = np.flatnonzero(shock_window(rec.time_s, timeline, min(rows, rec.effort.shape[0]))).astype(np.int64)
        effort = np.array(twin[steps])
    poses = path_poses(rec.scenario, times, planned_poses(rec))
    return SummaryInputs(times, poses, rows, steps, effort, rec.scenario.sha256())


def from_attachment(data: bytes | None) -> SummaryInputs | None:
    """The inputs from a log's attachment; None if there is none or it is unreadable."""
    if data is None:
        return None
    try:
        return SummaryInputs.from_bytes(data)
    except ValueError:
        return None


def log_summary_inputs(writer: Any, rec: RunRecord) -> SummaryInputs:
    """Compute what the summary of ``rec`` needs beyond its messages and attach it to ``writer`` (an
    open ``BagWriter`` on the run's log)."""
    from ft_bringup.summary import summary_inputs_of  # noqa: PLC0415 -- summary uses this module

    inputs = summary_inputs_of(rec)
    writer.add_attachment(ATTACHMENT_NAME, MEDIA_TYPE, inputs.to_bytes)  # encoded by the writer
    return inputs
