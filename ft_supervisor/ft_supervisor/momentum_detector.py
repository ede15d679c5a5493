"""``detection.method: momentum``: detection and isolation from measured q, qd and the commands only.

Each step (sample k, command k-1) the ``MomentumObserver`` gives the residual r and its bound b in the
observer's coordinates (serial: the joints; five-bar: the active pair). The rule (docs/DECISIONS.md):

1. Alarm: some monitored coordinate has its alarm statistic beyond its bound (``MomentumObserver.over``:
   in N m or in the metric M_c^-1; with ``detection.ramp_test`` also the ramp test of
   ``ft_supervisor.ramp_test``). The first alarm step opens a ``SignatureWindow`` for each onset from
   the step before it back ``LOOKBACK_STEPS``; the one whose best candidate explains the most residual
   energy is used (and names the onset). The fits use the metric M_c^-1 (``ft_supervisor.isolation``).
2. Decision, no earlier than ``debounce_steps`` alarm steps after it opened: the window's fits
   (``ft_supervisor.isolation``). One consistent actuator j with effectiveness estimate e and standard
   error se (from the residual's noise): full failure when e + 2 se < ``full_failure_below`` (with the
   ramp test, also when its fit on the ramp windows says so: ``_ramp_estimate``); otherwise
   partial (or full, if e < ``full_failure_below``) once the window has ``effectiveness_window_s``,
   or earlier once the estimate is sharp (``_sharp_partial``). Several consistent actuators: ambiguous
   (an event, once); none: unexplained. If the residual falls back inside the bound for
   ``debounce_steps`` steps before any decision, the alarm is dismissed (an event; no detection).
   Ambiguous or unexplained until ``isolation_timeout_s``: a detection of kind 'unisolated' (the
   supervisor stops the robot safely).
3. The observer takes the supervisor's view of the actuators (``observe_mode``): the expected torque is
   the command times each actuator's effectiveness (``mode.weights``; 0 once failed); failed joints
   are not monitored (serial) or not candidates. It is held at zero (restarted every step) during a
   failure's stage II, for ``settle_s`` after it and through a safe stop (the brake and the lock
   impact are torques the model cannot know), and restarted after a partial failure is compensated.
   A second alarm on a joint already known partial refines its effectiveness; so does, once per
   compensated joint, a fit in the degraded stage (slow motion: less of the model error the failure's own
   acceleration excites biases it) over ``REFINE_FACTOR`` effectiveness windows and on, until its
   standard error is at most ``REFINE_SE`` (at most ``REFINE_MAX_FACTOR`` windows).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from ft_msgs_py.codes import Stage
from ft_msgs_py.layouts import SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_scenario.model import Scenario
from ft_supervisor.detection import Detection
from ft_supervisor.isolation import MIN_EFFECTIVENESS_FIT, Candidate, SignatureWindow, isolate
from ft_supervisor.momentum_observer import MomentumObserver, uncertainty_factors
from ft_supervisor.parameter_error import ParameterErrorFit
from ft_supervisor.ramp_test import REFERENCE_STEPS, SignatureFits

REFINE_FACTOR = 3  # the degraded-stage refinement window's least length, in effectiveness windows (0.09 s)
REFINE_MAX_FACTOR = 20  # its greatest length, in effectiveness windows (0.6 s by default)
REFINE_SE = 0.01  # the refinement window grows until the effectiveness's standard error is at most this
REFINE_MIN_CHANGE = 0.005  # a refined effectiveness closer than this (relative) to the known one is not reported
EFFECTIVENESS_SE = 0.02  # the most a partial's estimate may move over the debounce steps of an early decision
SHARP_SE = 0.005  # the standard error (noise and declared model error) at which a partial is decided early
MAX_EFFECTIVENESS_FIT = 0.97  # a fit above this is no failure (the actuator delivers what is expected)
AMBIGUITY_FACTOR = 2.0  # the ambiguity margin in units of what model error and noise can leave unexplained
LOOKBACK_STEPS = 10  # onsets tried before the alarm step: the windows start up to this many steps earlier


class MomentumDetector:
    """The generalized-momentum detector (see the module docstring). Reads no truth."""

    needs_truth = False

    def __init__(self, observer: MomentumObserver, n: int, dt_s: float, debounce_steps: int,
                 max_unexplained: float, full_failure_below: float, effectiveness_window_steps: int,
                 isolation_timeout_steps: int, settle_steps: int, initial_active: np.ndarray,
                 parameter_fit: ParameterErrorFit | None = None) -> None:
        self.obs = observer
        self.fit = parameter_fit
        self.n = n
        self.dt = dt_s
        self.debounce = max(1, int(debounce_steps))
        self.max_unexplained = float(max_unexplained)
        self.full_below = float(full_failure_below)
        self.window_steps = max(self.debounce, int(effectiveness_window_steps))
        self.timeout_steps = max(self.window_steps, int(isolation_timeout_steps))
        self.settle_steps = int(settle_steps)
        self.effectiveness = np.ones(n)
        self.failed = np.zeros(n, dtype=bool)
        self.active = np.asarray(initial_active, dtype=bool).copy()
        self._hold_until = -1  # the observer is held (restarted) through this step
        self.refine_steps = REFINE_FACTOR * self.window_steps
        self.refine_max_steps = REFINE_MAX_FACTOR * self.window_steps
        self._refine: SignatureWindow | None = None  # a compensated joint's effectiveness, in slow motion
        self._refine_c: np.ndarray | None = None  # the parameter fit's estimate at its start (five-bar)
        self._stage = Stage.NORMAL
        self._refined: set[int] = set()
        self._window: SignatureWindow | None = None
        self._windows: list[SignatureWindow] = []  # one per onset tried (the lookback), latest first
        self._history: deque = deque(maxlen=LOOKBACK_STEPS)  # (r before, r, S^T, tau_exp) of past steps
        self._opened = -1
        self._quiet = 0
        self._ambiguous_reported = False
        self._sharp: list[tuple[int, float]] = []
        self._r_prev = np.zeros(0)
        self._phi_prev = np.zeros((0, 0))
        self._events: list[dict[str, Any]] = []
        self.residual = np.zeros(n)
        self.bound = np.zeros(n)
        self.alarm = np.zeros(n, dtype=bool)
        self.coordinates = np.zeros(n, dtype=bool)
        self._monitored = np.zeros(0, dtype=bool)
        self._ramp_step, self._ramp = -1, None  # the ramp windows' fits of a step (``_ramp_fits``)
        self.step = -1

    # --- the supervisor's view --------------------------------------------------------------
    def observe_mode(self, mode: SupervisorOutput) -> None:
        """The decision of this step: effectiveness, failed and active joints, stage, safe stop."""
        self.effectiveness = np.where(mode.failed, 0.0, np.clip(mode.weights, 0.0, 1.0))
        self.failed = mode.failed.copy()
        self.active = mode.active.copy()
        if mode.safe_stop or mode.stage == Stage.EMERGENCY:
            self._hold_until = max(self._hold_until, mode.step + self.settle_steps)
        self._stage = mode.stage

    def pop_events(self) -> list[dict[str, Any]]:
        out, self._events = self._events, []
        return out

    def _event(self, step: int, event: str, **fields: Any) -> None:
        self._events.append({"step": step, "time_s": round(step * self.dt, 9), "event": event, **fields})

    # --- one step --------------------------------------------------------------------------
    def update(self, sample: JointSample, truth: FaultTruth | None, tau_prev: np.ndarray) -> list[Detection]:
        """Detections at ``sample.step`` (``truth`` is ignored)."""
        k = sample.step
        self.step = k
        coords = self.obs.model.coordinates(self.active)
        prev_terms = self.obs.terms
        tau_exp = self.effectiveness * np.asarray(tau_prev, dtype=float)
        held = k <= self._hold_until
        if held:
            self.obs.reset()
            self._window = None
            self._refine = None  # its recursion restarts with the observer's
            self._history.clear()
        serial = self.obs.model.n == len(coords)
        self.obs.locked = np.array([bool(self.failed[c]) for c in coords]) if serial else None
        r = self.obs.update(sample.position, sample.velocity, tau_exp, coords, np.asarray(tau_prev, dtype=float))
        b = self.obs.bound
        monitored = ~self.obs.locked if serial else np.ones(len(coords), dtype=bool)
        over = self.obs.over() & monitored
        self._monitored = monitored
        self._publishable(coords, self.obs.r_alarm, b, over)
        r = np.where(monitored, r, 0.0)  # a failed (locked) joint's row holds its brake and lock torques
        phi = self._phi_update(sample, coords, held, monitored)
        out: list[Detection] = []
        if held or prev_terms is None or self.obs.terms is None:
            self._r_prev, self._phi_prev = r.copy(), phi.copy()
            self._history.clear()
            return out
        if self._window is None and over.any():
            self._open_windows(k)
            self._event(k, "RESIDUAL_ALARM", coordinates=[int(coords[i]) for i in np.flatnonzero(over)])
        if self._window is not None:
            metric = self.obs.metric_mass(prev_terms.mass)
            r_fit = self._corrected(r, phi)
            for w in self._windows:
                w.add(r_fit, prev_terms.s_t, tau_exp, metric)
            self._window = max(self._windows, key=_explained)
            det = self._decide(k)
            if det is not None:
                out.append(det)
        else:
            if self.fit is not None:
                self.fit.take_in(r, monitored)
            if self._stage == Stage.DEGRADED:
                det = self._refine_step(k, r, phi, prev_terms.s_t, tau_exp, self.obs.metric_mass(prev_terms.mass))
                if det is not None:
                    out.append(det)
        self._history.append((self._r_prev.copy(), self._phi_prev.copy(), r.copy(), phi.copy(), prev_terms.s_t,
                              tau_exp, self.obs.metric_mass(prev_terms.mass)))
        self._r_prev, self._phi_prev = r.copy(), phi.copy()
        return out

    def _phi_update(self, sample: JointSample, coords: tuple[int, ...], held: bool,
                    monitored: np.ndarray) -> np.ndarray:
        """The parameter regressor through the observer's recursion (restarted with it), monitored rows;
        an empty array without the fit."""
        if self.fit is None:
            return np.zeros((len(coords), 0))
        if held:
            self.fit.reset()
            self.fit.drop_pending()
        phi = self.fit.update(sample.position, sample.velocity, coords)
        return np.where(monitored[:, None], phi, 0.0)

    def _corrected(self, r: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """The residual of the identified model, r - Phi c (r itself without the fit)."""
        return r if self.fit is None else r - phi @ self.fit.c

    def _open_windows(self, k: int) -> None:
        """The windows of every onset tried: from the step before the alarm back ``LOOKBACK_STEPS``
        steps (as far as the observer has run since its last restart), each replayed to this step."""
        candidates = [j for j in range(self.n) if not self.failed[j]]
        hist = list(self._history)
        if self.fit is not None:  # the fit stops at the step ``delay`` before the alarm and is frozen
            self.fit.drop_pending()
            self.fit.solve()
        fix = self._corrected
        self._windows = [SignatureWindow(fix(self._r_prev, self._phi_prev), candidates, self.obs.k, self.dt,
                                         onset_step=k)]
        for back in range(1, len(hist) + 1):
            r_before, phi_before = hist[-back][0], hist[-back][1]
            w = SignatureWindow(fix(r_before, phi_before), candidates, self.obs.k, self.dt, onset_step=k - back)
            for _, _, r_h, phi_h, s_t_h, tau_h, m_h in hist[-back:]:
                w.add(fix(r_h, phi_h), s_t_h, tau_h, m_h)
            self._windows.append(w)
        self._window = self._windows[0]
        self._refine = None  # fed no more while the alarm's window is open: started again after it
        self._opened, self._quiet, self._ambiguous_reported = k, 0, False
        self._sharp = []  # (joint, effectiveness) of the decision steps (``_sharp_partial``)

    def _refine_step(self, k: int, r: np.ndarray, phi: np.ndarray, s_t: np.ndarray, tau_exp: np.ndarray,
                     mass: np.ndarray) -> Detection | None:
        """Once per compensated joint, in the degraded stage (slow motion, so little of the model error
        the failure's own acceleration excites): its effectiveness fitted over at least ``refine_steps``,
        and on until the estimate's standard error from the velocity noise is at most ``REFINE_SE`` (a
        weak torque needs longer; at most ``refine_max_steps``). The fit is on the residual of the
        identified model, r - Phi c, the parameter fit's c frozen at the window's start (r itself
        without the fit)."""
        if self._refine is None:
            weak = [j for j in range(self.n) if 0.0 < self.effectiveness[j] < 1.0 and j not in self._refined]
            if not weak:
                return None
            self._refine_c = None if self.fit is None else self.fit.c.copy()
            self._refine = SignatureWindow(self._refine_residual(self._r_prev, self._phi_prev), weak[:1],
                                           self.obs.k, self.dt)
        w = self._refine
        w.add(self._refine_residual(r, phi), s_t, tau_exp, mass)
        if w.steps < self.refine_steps:
            return None
        (fit,) = w.fits()
        known = float(self.effectiveness[fit.joint])
        se = known * w.effectiveness_standard_error(fit.joint, self.obs.k * self.obs.sigma_v)
        if se > REFINE_SE and w.steps < self.refine_max_steps:
            return None
        self._refine = None
        self._refined.add(fit.joint)
        eff = float(np.clip(known * fit.effectiveness, 0.0, 1.0))
        # the share of the window's residual energy the noise carries may stay unexplained too
        unexplained_max = self.max_unexplained + w.noise_fraction(self.obs.k * self.obs.sigma_v)
        if abs(fit.effectiveness - 1.0) < REFINE_MIN_CHANGE or fit.unexplained > unexplained_max:
            return None
        kind = "full" if eff < self.full_below else "partial"
        self._hold_until = max(self._hold_until, k + 1)
        return Detection(fit.joint, kind, k, k, eff if kind == "partial" else 0.0,
                         f"effectiveness refined over {w.steps} steps, standard error {se:.3g}")

    def _refine_residual(self, r: np.ndarray, phi: np.ndarray) -> np.ndarray:
        return r if self._refine_c is None else r - phi @ self._refine_c

    def _publishable(self, coords: tuple[int, ...], r: np.ndarray, b: np.ndarray, over: np.ndarray) -> None:
        self.residual = np.zeros(self.n)
        self.bound = np.zeros(self.n)
        self.alarm = np.zeros(self.n, dtype=bool)
        self.coordinates = np.zeros(self.n, dtype=bool)
        idx = list(coords)
        self.residual[idx], self.bound[idx], self.alarm[idx], self.coordinates[idx] = r, b, over, True

    def _decide(self, k: int) -> Detection | None:
        w = self._window
        assert w is not None
        age = k - self._opened + 1
        self._quiet = self._quiet + 1 if not self.alarm.any() else 0
        if age < self.debounce:
            return None
        known = {j: MAX_EFFECTIVENESS_FIT / e for j, e in enumerate(self.effectiveness) if 0.0 < e < 1.0}
        result = isolate(w.fits(), self.max_unexplained, MAX_EFFECTIVENESS_FIT, known, self._ambiguity_margin(w))
        if self._quiet >= self.debounce and result.status != "isolated":
            self._event(k, "RESIDUAL_ALARM_DISMISSED", opened_step=self._opened)
            self._window = None
            return None
        if result.status == "isolated":
            c = result.consistent[0]
            se = self._standard_error(c.joint)
            full_now = c.effectiveness + 2.0 * se < self.full_below
            settled = age >= self.window_steps
            onset = w.onset_step
            if not (full_now or settled) and self.effectiveness[c.joint] == 1.0:
                ramp = self._ramp_estimate(k, c.joint)  # the same actuator on the ramp windows
                if ramp is not None and MIN_EFFECTIVENESS_FIT <= ramp[0] and ramp[0] + 2.0 * ramp[1] < self.full_below:
                    full_now, onset, se = True, ramp[2], ramp[1]
                    c = Candidate(c.joint, ramp[0], c.unexplained)
            if settled and not full_now:
                c, onset = self._at_ramp_onset(k, c, onset)
            elif not full_now:
                settled, c, onset, se = self._sharp_partial(k, c, onset, se)
            if full_now or settled:
                known_eff = self.effectiveness[c.joint]
                absolute = c.effectiveness * (known_eff if 0.0 < known_eff < 1.0 else 1.0)
                kind = "full" if absolute < self.full_below else "partial"
                eff = float(np.clip(absolute, 0.0, 1.0)) if kind == "partial" else 0.0
                self._window = None
                return self._detected(k, c.joint, kind, eff, se, onset)
            return None
        self._sharp.clear()  # the sharp estimate's steps are consecutive isolated ones
        if result.status == "ambiguous" and not self._ambiguous_reported:
            self._ambiguous_reported = True
            self._event(k, "DETECTION_AMBIGUOUS", candidates=[
                {"joint": int(c.joint), "effectiveness": round(c.effectiveness, 4),
                 "unexplained": round(c.unexplained, 4)} for c in result.consistent])
        if age >= self.timeout_steps:
            self._window = None
            if result.status == "ambiguous":
                reason = "isolation ambiguous between joints " + ", ".join(str(c.joint) for c in result.consistent)
            else:
                best = result.fits[0] if result.fits else None
                reason = ("residual explained by no single actuator" + (
                    f" (best joint {best.joint}: {100 * best.unexplained:.0f} % unexplained, effectiveness "
                    f"{best.effectiveness:.3g})" if best is not None else ""))
            return Detection(-1, "unisolated", self._opened, k, 0.0, reason)
        return None

    def _sharp_partial(self, k: int, c: Candidate, onset: int, se: float) -> tuple[bool, Candidate, int, float]:
        """Before the full effectiveness window: a partial is decided once its estimate is sharp. The
        estimate is the one a decision would report (``_at_ramp_onset``); it is sharp when, for the last
        ``debounce_steps`` steps, the same joint was isolated with estimates within ``EFFECTIVENESS_SE``
        of each other, the window from its onset spans at least the observer's time constant 1 / K, and
        the standard error hypot(noise's, declared model error's) is at most ``SHARP_SE`` (3 standard
        errors within 0.015: no worse than the full window's measured estimates with the encoder). The
        model error's share is d_M |1 - e| (the most the declared inertia error's spill biases the fit
        in the metric M_c^-1) on the model's own residual, 0 on the identified model's (the spill is in
        Phi, so it leaves the corrected residual too)."""
        rep, rep_onset = self._at_ramp_onset(k, c, onset)
        w = next((x for x in self._windows if x.onset_step == rep_onset), self._window)
        assert w is not None
        se_noise = w.effectiveness_standard_error(rep.joint, self.obs.k * self.obs.sigma_v)
        known = self.effectiveness[rep.joint]
        scale = known if 0.0 < known < 1.0 else 1.0
        e_abs = rep.effectiveness * scale
        se_model = 0.0 if self.fit is not None else self.obs.d_m * abs(1.0 - e_abs)
        se_total = float(np.hypot(se_noise * scale, se_model))
        self._sharp.append((rep.joint, e_abs))
        recent = self._sharp[-self.debounce:]
        spans = k - rep_onset + 1 >= int(np.ceil(1.0 / (self.obs.k * self.dt)))
        sharp = (len(recent) == self.debounce and spans and se_total <= SHARP_SE
                 and all(j == rep.joint for j, _ in recent)
                 and max(e for _, e in recent) - min(e for _, e in recent) <= EFFECTIVENESS_SE)
        if not sharp:
            return False, c, onset, se
        return True, rep, rep_onset, se_total

    def _ramp_fits(self, k: int) -> tuple[SignatureFits, int] | None:
        """The candidates' fits on the ramp windows (``RampOnsetTest.signature_fits``: the mismatch and
        its position integral, so the sensors' noise averages out) and their onset step: over the same
        samples (from the lookback's first reference on) for every onset the lookback tries, the one
        whose best candidate explains the most. None without the ramp test (computed once a step)."""
        seq = self.obs.sequential
        if seq is None or self.obs.terms is None:
            return None
        if self._ramp_step == k:
            return self._ramp
        candidates = [j for j in range(self.n) if not self.failed[j]]
        t = self.obs.terms
        metric_inv = np.linalg.inv(self.obs.metric_mass(t.mass))
        length = k - (self._opened - LOOKBACK_STEPS) + REFERENCE_STEPS
        best, onset = None, -1
        for first in range(self._opened - LOOKBACK_STEPS, self._opened + 1):  # the first faulty sample
            f = seq.signature_fits(length, k - first + 1, candidates, metric_inv, t.noise_map, self._monitored)
            if f is not None and (best is None or f.best_explained() > best.best_explained()):
                best, onset = f, first
        self._ramp_step, self._ramp = k, (None if best is None else (best, onset))
        return self._ramp

    def _ramp_estimate(self, k: int, joint: int) -> tuple[float, float, int] | None:
        """(effectiveness, standard error, onset step) of ``joint`` on the ramp windows, or None."""
        got = self._ramp_fits(k)
        if got is None:
            return None
        fits, onset = got
        return {j: e for j, e, _ in fits.fits()}[joint], fits.standard_error(joint), onset

    def _at_ramp_onset(self, k: int, c: Candidate, onset: int) -> tuple[Candidate, int]:
        """With the ramp test: the candidate's fit on the window on r whose onset is the ramp windows'
        (their onsets are compared on the same samples; the lookback's windows on r are not, and the
        longer ones win with noise, a reference before the true onset biasing the estimate towards 1)."""
        got = self._ramp_fits(k)
        if got is None:
            return c, onset
        for w in self._windows:
            if w.onset_step == got[1]:
                fit = {f.joint: f for f in w.fits()}[c.joint]
                return Candidate(c.joint, fit.effectiveness, fit.unexplained), got[1]
        return c, onset

    def _ambiguity_margin(self, w: SignatureWindow) -> float:
        """How much more of the residual's energy than the best candidate another may leave unexplained
        and still count as an explanation: ``AMBIGUITY_FACTOR`` x (d_M^2, the most the declared inertia
        error can leave for the right actuator in the metric M_c^-1, + the noise's share)."""
        return AMBIGUITY_FACTOR * (self.obs.d_m ** 2 + w.noise_fraction(self.obs.k * self.obs.sigma_v))

    def _standard_error(self, joint: int) -> float:
        """Standard error of the effectiveness fit from the velocity noise (0 with exact sensors)."""
        w = self._window
        assert w is not None
        return w.effectiveness_standard_error(joint, self.obs.k * self.obs.sigma_v)

    def _detected(self, k: int, joint: int, kind: str, eff: float, se: float, onset: int) -> Detection:
        self._hold_until = max(self._hold_until, k + 1)  # restart from the new view of the actuators
        return Detection(joint, kind, onset, k, eff, f"effectiveness standard error {se:.3g}")


def _explained(w: SignatureWindow) -> float:
    """The residual energy the window's best single actuator explains (the generalized likelihood ratio
    of a change at the window's onset, in units of the noise variance): the onset estimate maximises it."""
    return w.best_explained()


def build_momentum_detector(scenario: Scenario) -> MomentumDetector:
    """The momentum detector of a validated scenario: the controller's model (its model error), the
    scenario's declared uncertainty and sensor noise."""
    from ft_robot_models.robots import build_manipulator  # noqa: PLC0415
    from ft_supervisor.momentum_observer import FiveBarMomentumModel, SerialMomentumModel  # noqa: PLC0415

    robot = scenario.robot
    det = scenario.detection
    dt = scenario.run.dt_s
    names = robot.joint_names
    ctl_model = build_manipulator(robot, scenario.controller.model_error)
    if robot.kind == "serial":
        v = robot.viscous_friction_nms_per_rad
        c = robot.coulomb_friction_nm
        model = SerialMomentumModel(ctl_model.dynamics.model, None if v is None else np.asarray(v, float),
                                    None if c is None else np.asarray(c, float))
    else:
        model = FiveBarMomentumModel(ctl_model)
    factors = uncertainty_factors(det.model_uncertainty)
    sequential = None
    if det.ramp_test == "always" or (det.ramp_test == "auto" and scenario.sensors.velocity_noise_std_rad_s > 0.0):
        from ft_supervisor.ramp_test import RampOnsetTest  # noqa: PLC0415

        sen = scenario.sensors
        sigma_q = float(np.hypot(sen.position_noise_std_rad, sen.position_quantum_rad / np.sqrt(12.0)))
        sequential = RampOnsetTest(dt, det.noise_sigmas, det.threshold_floor_nm, sen.velocity_noise_std_rad_s,
                                   sigma_q)
    observer = MomentumObserver(model, det.observer_gain_per_s, dt, scenario.sensors.velocity_noise_std_rad_s,
                                det.noise_sigmas, det.threshold_floor_nm, factors, det.alarm_filter_per_s,
                                sequential)
    fit = None
    if det.parameter_fit == "always" or (det.parameter_fit == "auto" and robot.kind == "fivebar"):
        from ft_supervisor.parameter_error import build_parameter_fit  # noqa: PLC0415

        # the residual's per-step noise: the velocity noise through p, or the floor's share of one sigma
        noise = max(det.observer_gain_per_s * scenario.sensors.velocity_noise_std_rad_s,
                    det.threshold_floor_nm / det.noise_sigmas)
        fit = build_parameter_fit(robot.kind, ctl_model, det.observer_gain_per_s, dt, det.model_uncertainty,
                                  factors[0], noise, scenario.steps(det.parameter_fit_delay_s))
    active = np.array(scenario.initial_active)
    return MomentumDetector(observer, len(names), dt, det.debounce_steps, det.max_unexplained,
                            det.full_failure_below, scenario.steps(det.effectiveness_window_s),
                            scenario.steps(det.isolation_timeout_s), scenario.steps(det.settle_s),
                            active, fit)
