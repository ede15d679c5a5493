"""Detection grid of the momentum detector (issue 11): prints a table against the targets.

Every joint of both robots, failure onsets every 0.5 s from 0.5 to 9.5 s (``--onsets``), full and
partial (effectiveness 0.5) failures, the controller's model error 1 % (inertia = com = 0.01) and
5 % CoM / 10 % inertia, exact sensors and an encoder's (``NOISY``). Each (robot, error, sensors) runs
the fault-free motion once with the momentum detector and keeps a copy of the four cores at every
onset step; each case continues its copy with the fault injected into the plant's actuators for
``--window`` seconds (detection needs no more: the failure is found, or not, within it). One
continuation is checked against a straight run of the same scenario with the fault (identical).

False alarms: the fault-free runs themselves, plus ``--seeds`` noise seeds of ``serial_nominal`` and
``parallel_nominal`` at both error levels (the issue asks for 100; the default is 10 to stay short).

Noise (``NOISY``): a 20-bit absolute encoder (quantum 2 pi / 2^20 = 6.0e-6 rad) and a velocity noise
of 1e-3 rad/s std, about what a backward difference of that encoder at 1 kHz (quantisation step
6e-3 rad/s) gives after the usual low-pass filtering. The sensor model draws the velocity noise
white, per sample.

Usage: ``.venv/bin/python benchmarks/detection.py [--onsets 0.5:9.5:0.5] [--seeds 10] [--window 0.06]``
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ft_controller.controller_core import build_controller_core
from ft_scenario.scenario import load_scenario
from ft_sim.actuators import ActuatorBank, ActuatorFault
from ft_sim.simulator_core import build_simulator_core
from ft_supervisor.detectability import loss_margin, lost_generalized_torque
from ft_supervisor.planner_core import build_planner_core
from ft_supervisor.supervisor_core import build_supervisor_core

NOISY = ["sensors.position_quantum_rad=6.0e-6", "sensors.velocity_noise_std_rad_s=0.001"]
ERRORS = {"1%": ["controller.model_error.inertia=0.01", "controller.model_error.com=0.01"],
          "5%com/10%inertia": ["controller.model_error.inertia=0.1", "controller.model_error.com=0.05"]}
ROBOTS = {"serial": "serial_nominal", "fivebar": "parallel_nominal"}
EXTRA: list[str] = []  # --set overrides of every run
STRONG_NM = 2.0  # the fourth pass's ad hoc scope (|tau| >= 2 N m at the onset), printed for comparison only


class Loop:
    """The direct runner's lockstep (docs/ARCHITECTURE.md), one step at a time, copyable."""

    def __init__(self, scenario) -> None:  # noqa: ANN001
        self.sim = build_simulator_core(scenario)
        self.ctl = build_controller_core(scenario)
        self.sup = build_supervisor_core(scenario)
        self.plan = build_planner_core(scenario)
        self.mode_prev = self.sup.initial_mode()
        self.sample = self.sim.sample()
        self.desired = self.plan.desired(0, self.sample, self.mode_prev)
        self.cmd_prev = np.zeros(self.sim.n)
        self.k = 0

    def step(self) -> np.ndarray:
        """One step; returns the command."""
        if self.k > 0:
            self.sample = self.sim.sample()
        cmd = self.ctl.compute(self.sample, self.desired, self.mode_prev)
        mode = self.sup.update(self.sample, None, self.cmd_prev)
        desired_next = self.plan.desired(self.k + 1, self.sample, self.mode_prev)
        self.sim.step(cmd, self.mode_prev)
        self.mode_prev, self.desired, self.cmd_prev = mode, desired_next, cmd
        self.k += 1
        return cmd


@dataclass
class Case:
    robot: str
    error: str
    sensors: str
    joint: str
    onset_s: float
    kind: str
    torque_at_onset: float
    lost_nm: float = math.nan  # the joint torque the actuator no longer delivers at the onset [N m]
    margin: float = math.nan  # ft_supervisor.detectability.loss_margin at the onset (> 1: detectable)
    lost_gen_nm: float = math.nan  # |F_i| of the coordinate with the largest |F_i| / b_i [N m]
    bound_nm: float = math.nan  # b_i of that coordinate [N m]
    detected: bool = False
    latency_s: float = math.nan
    isolated: str | None = None
    kind_found: str | None = None
    effectiveness: float = math.nan  # the first detection's estimate
    settled_effectiveness: float = math.nan  # what the supervisor acts on ``--settle`` s after the onset
    settled_kind: str | None = None  # 'partial' or 'full' at that time
    settled_after_s: float = math.nan  # the last change of that estimate, after the onset [s]
    false_alarm_before: bool = False

    @property
    def detectable(self) -> bool:
        return self.margin > 1.0


def inject(loop: Loop, joint: int, k_f: int, kind: str, eff: float) -> None:
    acts = loop.sim.plant.actuators
    loop.sim.plant.actuators = ActuatorBank(acts.n, acts.dt_s, [ActuatorFault(joint, k_f * acts.dt_s, kind, eff)],
                                            acts.torque_limits_nm)


def scope(loop: Loop, joint: int, lost_nm: float) -> tuple[float, float, float]:
    """(margin, |F_i|, b_i) of a loss of ``lost_nm`` at ``joint`` against the detector's own bound at
    the loop's last sample (``ft_supervisor.detectability``), i the coordinate of the largest |F_i| / b_i."""
    obs = loop.sup.detector.obs
    f = np.abs(lost_generalized_torque(obs, joint, lost_nm))
    i = int(np.argmax(f / obs.bound))
    return loss_margin(obs, joint, lost_nm), float(f[i]), float(obs.bound[i])


def run_config(robot: str, error: str, noisy: bool, onsets: list[float], window_s: float,
               settle_s: float = 0.0) -> tuple[list[Case], int]:
    """Every case of one (robot, error, sensors): the first detection within ``window_s`` of the onset
    and, for a partial failure found as partial, the effectiveness the supervisor acts on ``settle_s``
    after the onset (its degraded-stage refinement included)."""
    s = load_scenario(ROBOTS[robot], ["detection.method=momentum", *ERRORS[error], *(NOISY if noisy else []), *EXTRA])
    dt = s.run.dt_s
    names = s.robot.joint_names
    steps = s.num_steps
    onset_steps = {int(round(t / dt)): t for t in onsets}
    loop = Loop(s)
    snapshots: dict[int, Loop] = {}
    cmds = np.zeros((steps + 1, len(names)))
    for k in range(steps + 1):
        if k in onset_steps:
            snapshots[k] = copy.deepcopy(loop)
        cmds[k] = loop.step()
    nominal_false = len(loop.sup.detections)
    cases = []
    window = int(round(window_s / dt))
    settle = int(round(settle_s / dt))
    for k_f, t_f in sorted(onset_steps.items()):
        for j, name in enumerate(names):
            for kind, eff in (("full", 0.0), ("partial", 0.5)):
                tau = float(abs(cmds[k_f, j]))
                c = Case(robot, error, "encoder" if noisy else "exact", name, t_f, kind, tau, (1.0 - eff) * tau)
                c.margin, c.lost_gen_nm, c.bound_nm = scope(snapshots[k_f], j, (1.0 - eff) * cmds[k_f, j])
                run = copy.deepcopy(snapshots[k_f])
                c.false_alarm_before = bool(run.sup.detections)
                inject(run, j, k_f, kind, eff)
                before = len(run.sup.detections)
                for _ in range(window):
                    run.step()
                    if len(run.sup.detections) > before:
                        break
                dets = run.sup.detections[before:]
                if dets:
                    d = dets[0]
                    c.detected = True
                    c.latency_s = (d.detected_step - k_f) * dt
                    c.isolated = names[d.joint] if d.joint >= 0 else None
                    c.kind_found = d.kind
                    c.effectiveness = d.effectiveness
                    if kind == "partial" and d.kind == "partial" and d.joint == j and settle > 0:
                        settled(run, c, j, k_f, settle, dt)
                cases.append(c)
    return cases, nominal_false


def settled(run: Loop, c: Case, j: int, k_f: int, settle: int, dt: float) -> None:
    """Run on to ``settle`` steps after the onset; the effectiveness of ``j`` the supervisor's mode
    carries then (0 once handled as full) and the time of its last change."""
    last = (float(run.mode_prev.weights[j]), bool(run.mode_prev.failed[j]))
    changed = run.k - 1
    while run.k <= k_f + settle:  # past the run's end too: the planner holds the path's end
        run.step()
        now = (float(run.mode_prev.weights[j]), bool(run.mode_prev.failed[j]))
        if now != last:
            last, changed = now, run.k - 1
    c.settled_kind = "full" if last[1] else "partial"
    c.settled_effectiveness = 0.0 if last[1] else last[0]
    c.settled_after_s = (changed - k_f) * dt


def check_continuation(window_s: float) -> float:
    """A copied-and-injected continuation equals a straight run with the fault in the scenario."""
    s = load_scenario("serial_nominal", ["detection.method=momentum", *ERRORS["1%"], *NOISY])
    k_f = 3000
    straight = load_scenario("serial_nominal", ["detection.method=momentum", *ERRORS["1%"], *NOISY,
                                                "faults=[{joint: phi2, time_s: 3.0, kind: full}]"])
    a, b = Loop(s), Loop(straight)
    for _ in range(k_f):
        a.step()
    a = copy.deepcopy(a)
    inject(a, 1, k_f, "full", 0.0)
    for _ in range(k_f):
        b.step()
    worst = 0.0
    for _ in range(int(round(window_s / 0.001))):
        worst = max(worst, float(np.max(np.abs(a.step() - b.step()))))
    return worst


def seeds_false_alarms(seeds: int, robots: list[str] | None = None) -> dict[tuple[str, str], int]:
    """Detections in the fault-free runs of ``seeds`` noise seeds, per (robot, model error)."""
    out = {}
    for robot, name in ROBOTS.items():
        if robots is not None and robot not in robots:
            continue
        for error in ERRORS:
            count = 0
            for seed in range(seeds):
                loop = Loop(load_scenario(name, ["detection.method=momentum", *ERRORS[error], *NOISY,
                                                 f"sensors.seed={seed}", *EXTRA]))
                for _ in range(loop.sim.num_steps + 1):
                    loop.step()
                count += len(loop.sup.detections)
                print(f"  {robot} {error} seed {seed}: {len(loop.sup.detections)} detection(s), {count} so far",
                      file=sys.stderr, flush=True)
            out[(robot, error)] = count
    return out


def write_cases(path: str, cases: list[Case]) -> None:
    """Every case as one CSV row (the fields of ``Case``)."""
    import csv  # noqa: PLC0415
    from dataclasses import asdict, fields  # noqa: PLC0415

    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=[f.name for f in fields(Case)])
        w.writeheader()
        for c in cases:
            w.writerow(asdict(c))


def pct(values: list[float], q: float) -> float:
    """The q-th percentile (linear interpolation); infinite where it interpolates into a miss."""
    if not values:
        return math.nan
    out = float(np.percentile(values, q))
    return math.inf if math.isnan(out) and any(math.isinf(v) for v in values) else out


def _listed(cases: list[Case], limit: int = 8) -> str:
    """``joint@onset(lost joint torque; |F| / b in N m, margin)`` of each case, at most ``limit``."""
    txt = ", ".join(f"{c.joint}@{c.onset_s:g}({c.lost_nm:.2g}; {c.lost_gen_nm:.2g}/{c.bound_nm:.2g}, "
                    f"m {c.margin:.2f})" for c in cases[:limit])
    return (txt + (f", +{len(cases) - limit}" if len(cases) > limit else "")) or "-"


def _ms(values: list[float]) -> str:
    """p50 / p95 / max of latencies [ms] (a miss is infinite)."""
    if not values:
        return "- / - / -"
    return " / ".join("miss" if math.isinf(v) else f"{v:.0f}" for v in (pct(values, 50), pct(values, 95), max(values)))


def _latency(c: Case) -> float:
    """A full failure's latency [ms], infinite unless isolated to the right joint (as the tables before)."""
    return 1000 * c.latency_s if c.detected and c.isolated == c.joint else math.inf


def report(cases: list[Case], robots: list[str], errors: list[str], sensor_sets: list[str], settle_s: float) -> None:
    """The tables against the targets, scoped by ``ft_supervisor.detectability`` (docs/DECISIONS.md)."""
    rows = [(r, e, s) for r in robots for e in errors for s in sensor_sets]
    pick = {row: [c for c in cases if (c.robot, c.error, c.sensors) == row] for row in rows}
    print("Full failures (detectable: the lost generalized torque beyond the detector's own bound at the onset, "
          "margin > 1; a miss counts as infinite)\n")
    print("| robot | model error | sensors | isolated right (all) | detectable | detectable: isolated right | "
          "detectable: latency p50 / p95 / max [ms] | undetectable found | all: p95 / max [ms] | "
          "old scope >= 2 N m: p95 / max [ms] |")
    print("|" + "---|" * 10)
    for row in rows:
        full = [c for c in pick[row] if c.kind == "full"]
        det = [c for c in full if c.detectable]
        right = [c for c in full if c.detected and c.isolated == c.joint]
        lat = [_latency(c) for c in det]
        found = [c for c in full if not c.detectable and c.detected and c.isolated == c.joint]
        strong = [_latency(c) for c in full if c.torque_at_onset >= STRONG_NM]
        every = [_latency(c) for c in full]
        print(f"| {' | '.join(row)} | {len(right)}/{len(full)} | {len(det)}/{len(full)} | "
              f"{sum(math.isfinite(v) for v in lat)}/{len(det)} | {_ms(lat)} | {len(found)}/{len(full) - len(det)} | "
              f"{_ms(every).split(' / ', 1)[1]} | {_ms(strong).split(' / ', 1)[1]} ({len(strong)}) |")
    print("\nPartial failures 0.5 (detectable: half the torque against the same bound; first: the first "
          f"detection's estimate; settled: what the supervisor acts on {settle_s:g} s after the onset)\n")
    print("| robot | model error | sensors | right within 50 ms (all) | detectable | detectable: right within 50 ms | "
          "first estimate error p95 / max: all found, detectable | settled estimate error p95 / max | "
          "settled by (max) [s] | reported as full |")
    print("|" + "---|" * 10)
    for row in rows:
        part = [c for c in pick[row] if c.kind == "partial"]
        ok = [c for c in part if c.detected and c.isolated == c.joint and c.latency_s <= 0.05]
        det = [c for c in part if c.detectable]
        det_ok = [c for c in ok if c.detectable]
        first = [abs(c.effectiveness - 0.5) for c in ok if c.kind_found == "partial"]
        first_det = [abs(c.effectiveness - 0.5) for c in det_ok if c.kind_found == "partial"]
        sett = [abs(c.settled_effectiveness - 0.5) for c in ok if c.kind_found == "partial"
                and math.isfinite(c.settled_effectiveness)]
        after = [c.settled_after_s for c in ok if math.isfinite(c.settled_after_s)]
        as_full = [c for c in part if c.detected and c.kind_found == "full"]
        print(f"| {' | '.join(row)} | {len(ok)}/{len(part)} | {len(det)}/{len(part)} | {len(det_ok)}/{len(det)} | "
              f"{pct(first, 95):.3f} / {max(first, default=math.nan):.3f}, "
              f"{pct(first_det, 95):.3f} / {max(first_det, default=math.nan):.3f} | "
              f"{pct(sett, 95):.3f} / {max(sett, default=math.nan):.3f} | {max(after, default=math.nan):.3f} | "
              f"{len(as_full)} |")
    print("\nCases per row: joint@onset(lost joint torque [N m]; |F_i| / b_i [N m] of the coordinate of the largest "
          "ratio, margin)")
    for row in rows:
        full = [c for c in pick[row] if c.kind == "full"]
        part = [c for c in pick[row] if c.kind == "partial"]
        print(f"\n{' '.join(row)}:")
        print(f"  full, undetectable: {_listed([c for c in full if not c.detectable])}")
        print(f"  full, detectable and missed or later than 20 ms: "
              f"{_listed([c for c in full if c.detectable and _latency(c) > 20])}")
        print(f"  full, detectable and later than 10 ms: "
              f"{_listed([c for c in full if c.detectable and 10 < _latency(c) <= 20])}")
        print(f"  full, found as partial: {_listed([c for c in full if c.detected and c.kind_found == 'partial'])}")
        print(f"  full, misses (not isolated right within the window): "
              f"{_listed([c for c in full if not (c.detected and c.isolated == c.joint)])}")
        miss = [c for c in part if not (c.detected and c.isolated == c.joint and c.latency_s <= 0.05)]
        print(f"  partial, undetectable: {_listed([c for c in part if not c.detectable])}")
        print(f"  partial, detectable and not right within 50 ms: {_listed([c for c in miss if c.detectable])}")
        print(f"  partial, misses (all): {_listed(miss)}")
        worst = sorted((c for c in part if c.kind_found == "partial" and c.isolated == c.joint),
                       key=lambda c: -abs(c.effectiveness - 0.5))[:3]
        print("  partial, largest first-estimate errors: " + (", ".join(
            f"{c.joint}@{c.onset_s:g}: first {c.effectiveness:.3f} at {1000 * c.latency_s:.0f} ms, settled "
            f"{c.settled_effectiveness:.3f} by {c.settled_after_s:.3f} s" for c in worst) or "-"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--onsets", default="0.5:9.5:0.5", help="first:last:step [s] (default 0.5:9.5:0.5)")
    ap.add_argument("--seeds", type=int, default=10, help="noise seeds of the fault-free runs (default 10)")
    ap.add_argument("--window", type=float, default=0.06, help="time after the onset a case runs [s]")
    ap.add_argument("--settle", type=float, default=1.5,
                    help="time after the onset at which a partial failure's settled estimate is read [s] (0: none)")
    ap.add_argument("--robots", default="serial,fivebar")
    levels = ",".join(ERRORS)
    ap.add_argument("--errors", default=levels, help=f"model-error levels (default {levels.replace('%', '%%')})")
    ap.add_argument("--sensors", default="exact,encoder", help="exact, encoder or both (default)")
    ap.add_argument("--cases", metavar="CSV", help="write every case to this CSV file")
    ap.add_argument("--no-grid", action="store_true", help="only the false alarms over --seeds noise seeds")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a scenario override applied to every run (e.g. detection.noise_sigmas=4)")
    args = ap.parse_args(argv)
    EXTRA[:] = args.set
    if args.no_grid:
        t0 = time.perf_counter()
        fa = seeds_false_alarms(args.seeds, args.robots.split(","))
        print(f"false alarms over {args.seeds} noise seeds (encoder noise), per (robot, error): {fa}")
        print(f"wall {time.perf_counter() - t0:.0f} s")
        return 0
    a, b, st = (float(x) for x in args.onsets.split(":"))
    onsets = [round(x, 6) for x in np.arange(a, b + 1e-9, st)]
    t0 = time.perf_counter()
    diff = check_continuation(args.window)
    print(f"copied continuation vs straight run: max command difference {diff:.3g} N m")
    cases: list[Case] = []
    nominal_false = {}
    errors, sensor_sets = args.errors.split(","), args.sensors.split(",")
    for name in errors:
        if name not in ERRORS:
            print(f"benchmarks/detection.py: --errors: unknown level {name!r} (known: {', '.join(ERRORS)})")
            return 2
    for name in sensor_sets:
        if name not in ("exact", "encoder"):
            print(f"benchmarks/detection.py: --sensors: unknown value {name!r} (exact, encoder)")
            return 2
    for robot in args.robots.split(","):
        for error in errors:
            for noisy in [s == "encoder" for s in sensor_sets]:
                got, nf = run_config(robot, error, noisy, onsets, args.window, args.settle)
                cases += got
                nominal_false[(robot, error, "encoder" if noisy else "exact")] = nf
                print(f"  {robot:7s} {error:17s} {'encoder' if noisy else 'exact':7s}: {len(got)} cases "
                      f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    print(f"\n{len(cases)} cases, onsets {onsets[0]}..{onsets[-1]} s every {st} s, window {args.window} s, "
          f"partial estimates followed to {args.settle} s after the onset\n")
    report(cases, args.robots.split(","), errors, sensor_sets, args.settle)
    if args.cases:
        write_cases(args.cases, cases)
    print("\nTargets: full isolated right where the actuator carries torque, latency p95 <= 10 ms and max "
          "<= 20 ms; partial 0.5 within 50 ms, effectiveness within 0.05.")
    wrong_kind = [c for c in cases if c.kind == "partial" and c.detected and c.kind_found != "partial"]
    print(f"partial cases reported as full: {len(wrong_kind)}; "
          f"fault-free runs with a detection: {sum(nominal_false.values())} {nominal_false}")
    if args.seeds:
        fa = seeds_false_alarms(args.seeds, args.robots.split(","))
        print(f"false alarms over {args.seeds} noise seeds (encoder noise), per (robot, error): {fa}")
    print(f"wall {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
