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
from ft_supervisor.planner_core import build_planner_core
from ft_supervisor.supervisor_core import build_supervisor_core

NOISY = ["sensors.position_quantum_rad=6.0e-6", "sensors.velocity_noise_std_rad_s=0.001"]
ERRORS = {"1%": ["controller.model_error.inertia=0.01", "controller.model_error.com=0.01"],
          "5%com/10%inertia": ["controller.model_error.inertia=0.1", "controller.model_error.com=0.05"]}
ROBOTS = {"serial": "serial_nominal", "fivebar": "parallel_nominal"}
EXTRA: list[str] = []  # --set overrides of every run
STRONG_NM = 2.0  # the latency column of the failures of actuators carrying at least this torque at the onset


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
    detected: bool = False
    latency_s: float = math.nan
    isolated: str | None = None
    kind_found: str | None = None
    effectiveness: float = math.nan
    false_alarm_before: bool = False


def inject(loop: Loop, joint: int, k_f: int, kind: str, eff: float) -> None:
    acts = loop.sim.plant.actuators
    loop.sim.plant.actuators = ActuatorBank(acts.n, acts.dt_s, [ActuatorFault(joint, k_f * acts.dt_s, kind, eff)],
                                            acts.torque_limits_nm)


def run_config(robot: str, error: str, noisy: bool, onsets: list[float], window_s: float) -> tuple[list[Case], int]:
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
    for k_f, t_f in sorted(onset_steps.items()):
        for j, name in enumerate(names):
            for kind, eff in (("full", 0.0), ("partial", 0.5)):
                c = Case(robot, error, "encoder" if noisy else "exact", name, t_f, kind, float(abs(cmds[k_f, j])))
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
                cases.append(c)
    return cases, nominal_false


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
    return float(np.percentile(values, q)) if values else math.nan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--onsets", default="0.5:9.5:0.5", help="first:last:step [s] (default 0.5:9.5:0.5)")
    ap.add_argument("--seeds", type=int, default=10, help="noise seeds of the fault-free runs (default 10)")
    ap.add_argument("--window", type=float, default=0.06, help="time after the onset a case runs [s]")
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
                got, nf = run_config(robot, error, noisy, onsets, args.window)
                cases += got
                nominal_false[(robot, error, "encoder" if noisy else "exact")] = nf
                print(f"  {robot:7s} {error:17s} {'encoder' if noisy else 'exact':7s}: {len(got)} cases "
                      f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    print(f"\n{len(cases)} cases, onsets {onsets[0]}..{onsets[-1]} s every {st} s, window {args.window} s\n")
    header = ("| robot | model error | sensors | full: isolated right | latency p50 / p95 / max [ms] | "
              "|tau| >= 2 N m: p95 / max [ms] | partial 0.5: right within 50 ms | eff. error p95 / max | "
              "misses (|tau| at onset) |")
    print(header)
    print("|" + "---|" * 9)
    for robot in args.robots.split(","):
        for error in errors:
            for sensors in sensor_sets:
                sel = [c for c in cases if (c.robot, c.error, c.sensors) == (robot, error, sensors)]
                full = [c for c in sel if c.kind == "full"]
                right = [c for c in full if c.detected and c.isolated == c.joint]
                lat = [1000 * c.latency_s for c in right]
                strong = [c for c in full if c.torque_at_onset >= STRONG_NM]
                lat_strong = [1000 * c.latency_s if c.detected and c.isolated == c.joint else math.inf for c in strong]
                part = [c for c in sel if c.kind == "partial"]
                pr = [c for c in part if c.detected and c.isolated == c.joint and c.latency_s <= 0.05]
                eff_err = [abs(c.effectiveness - 0.5) for c in pr if c.kind_found == "partial"]
                misses = [c for c in full if not (c.detected and c.isolated == c.joint)]
                miss_txt = ", ".join(f"{c.joint}@{c.onset_s:g}({c.torque_at_onset:.2g})" for c in misses[:6])
                if len(misses) > 6:
                    miss_txt += f", +{len(misses) - 6}"
                print(f"| {robot} | {error} | {sensors} | {len(right)}/{len(full)} | "
                      f"{pct(lat, 50):.0f} / {pct(lat, 95):.0f} / {max(lat, default=math.nan):.0f} | "
                      f"{pct(lat_strong, 95):.0f} / {max(lat_strong, default=math.nan):.0f} ({len(strong)}) | "
                      f"{len(pr)}/{len(part)} | {pct(eff_err, 95):.3f} / {max(eff_err, default=math.nan):.3f} | "
                      f"{miss_txt or '-'} |")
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
