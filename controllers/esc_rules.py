"""``esc-rules``: stability control as production ESC does it, on top of ``abs-rules``.

It never touches the driver's steering and does nothing below its thresholds; past them it
brakes one wheel through the modulator (active build, on top of what ABS and the driver ask
for) to make a corrective yaw moment:

- the reference: the driver's measured steer read as a yaw rate through the linear
  single-track model, r_ss = v delta / (l + K v^2), followed by a first-order lag of
  ``REFERENCE_TIME_S`` (the car's own yaw response), bounded by
  ``car_loops.YAW_FRICTION_SHARE`` mu_hat g / v (Rajamani, Vehicle Dynamics and Control,
  2nd ed., section 8.4; mu_hat the friction sensor's estimate);
- oversteer, the car yawing more than asked, (r - r_ref) sign(r) above the deadband
  max(``DEADBAND_RADPS``, ``DEADBAND_SHARE`` |r_ref|), or the sideslip phase plane
  -sign(r) (beta_dot + ``PHASE_SLOPE`` beta) above ``PHASE_GATE_RADPS`` (the rear sliding
  out; beta from the running estimator's ``beta_hat_rad``, never the truth): the outer
  front wheel is braked;
- understeer, the car yawing less than asked by more than the (wider) understeer
  deadband: the inner rear wheel is braked;
- the brake torque on that wheel is ``GAIN_NM_PER_RADPS`` times the yaw-rate error past the
  deadband (the phase plane's excess for sideslip), at most the wheel's R mu_hat Fz_hat
  (no more than the tyre can use), built by the pump (``ACTIVE_BUILD``) where it is above
  what the wheel already has, never on a wheel whose ABS channel is in control;
- an intervention ends after the errors have stayed inside half the deadbands for
  ``EXIT_S``; none below ``MIN_SPEED_MPS`` (15 km/h, FMVSS 126's lower bound).

Every threshold is chosen (Bosch publishes none: van Zanten's papers give the structure, a
yaw-rate error and a sideslip gate acting through individual wheels' brake slip), then
checked on FMVSS 126 (``mjslip fmvss126 --controller esc-rules``) and ISO 3888-2
(``mjslip limit double-lane-change --controller esc-rules``): the table on docs/control.md.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mjslip.controllers import car_loops, register
from mjslip.controllers.abs_rules import FREE, AbsRules
from mjslip.vehicle.brakes import ACTIVE_BUILD

REFERENCE_TIME_S = 0.15
DEADBAND_RADPS = np.radians(3.0)
DEADBAND_SHARE = 0.1
UNDERSTEER_DEADBAND_RADPS = np.radians(5.0)
PHASE_SLOPE = 2.5
PHASE_GATE_RADPS = np.radians(10.0)
GAIN_NM_PER_RADPS = 8000.0
EXIT_S = 0.3
MIN_SPEED_MPS = 15.0 / 3.6
BETA_FILTER_S = 0.05


class GateReading(NamedTuple):
    """One tick of ``StabilityGate``: all yaw rates in rad/s."""

    intervening: bool
    """Past a threshold now, or since then not yet calm for ``EXIT_S``."""
    turn: float
    """The sign of the turn (+1 left), from the yaw rate (the reference's when nearly none)."""
    r_ref: float
    """The yaw-rate reference (single-track model, lag, friction bound)."""
    deadband: float
    understeer_deadband: float
    oversteer: float
    """How far past the oversteer thresholds, the yaw error's or the phase plane's (>= 0)."""
    understeer: float
    """How far past the understeer deadband (>= 0)."""
    phase: float
    """How far the sideslip phase plane is past ``PHASE_GATE_RADPS`` (>= 0)."""


class StabilityGate:
    """The reference, deadbands, sideslip phase plane, exit timing and minimum speed of the
    module doc, per tick: what ``esc-rules`` and ``narma_yaw.YawMomentLaw`` share (they
    differ in the brake torque they ask for once past a threshold)."""

    def __init__(self, params, dt_s: float):
        self.dt = dt_s
        self.reference = car_loops.YawReference(params)
        self.ref_gain = float(-np.expm1(-dt_s / REFERENCE_TIME_S))
        self.beta_gain = float(-np.expm1(-dt_s / BETA_FILTER_S))
        self.reset()

    def reset(self) -> None:
        self.r_ref = 0.0
        self.beta = None
        self.beta_rate = 0.0
        self.quiet_s = 0.0
        self.intervening = False

    def __call__(self, steer_rad: float, readings, estimates) -> GateReading | None:
        """This tick's thresholds for a measured (or the driver's) steer; None below the
        minimum speed, where nothing may intervene."""
        vx = readings["sensor_vx_mps"]
        self._track_beta(estimates.get("beta_hat_rad", 0.0))
        r = readings["imu_yaw_rate_radps"]
        r_ss = self.reference(steer_rad, vx, readings["sensor_mu"])
        self.r_ref += self.ref_gain * (r_ss - self.r_ref)
        if vx <= MIN_SPEED_MPS:
            self.intervening = False
            return None
        turn = np.sign(r) if abs(r) > 1e-3 else np.sign(self.r_ref)
        over = (r - self.r_ref) * turn
        deadband = max(DEADBAND_RADPS, DEADBAND_SHARE * abs(self.r_ref))
        understeer_deadband = max(UNDERSTEER_DEADBAND_RADPS, DEADBAND_SHARE * abs(self.r_ref))
        phase = -turn * (self.beta_rate + PHASE_SLOPE * self.beta)
        oversteer = max(over - deadband, phase - PHASE_GATE_RADPS, 0.0)
        understeer = max(-over - understeer_deadband, 0.0)
        calm = (abs(over) < deadband / 2 and phase < PHASE_GATE_RADPS / 2)
        self.quiet_s = self.quiet_s + self.dt if calm else 0.0
        if oversteer > 0 or understeer > 0:
            self.intervening = True
        elif self.intervening and self.quiet_s > EXIT_S:
            self.intervening = False
        return GateReading(self.intervening, float(turn), self.r_ref, deadband,
                           understeer_deadband, float(oversteer), float(understeer),
                           max(phase - PHASE_GATE_RADPS, 0.0))

    def _track_beta(self, beta: float) -> None:
        if self.beta is None:
            self.beta = beta
        before = self.beta
        self.beta = before + self.beta_gain * (beta - before)
        self.beta_rate += self.beta_gain * ((self.beta - before) / self.dt - self.beta_rate)


@register
class EscRules(AbsRules):
    name = "esc-rules"
    description = ("rule-based stability control (yaw-rate error against a single-track "
                   "reference, sideslip phase-plane gate, single-wheel braking) on top of "
                   "abs-rules; never steers")
    oracle = False
    default_estimator = "default"

    def __init__(self, plan, seed: int = 0, **abs_settings):
        self.gate = StabilityGate(plan.params, plan.control_dt_s)  # before AbsRules' reset
        super().__init__(plan, seed, **abs_settings)

    def reset(self) -> None:
        super().reset()
        self.gate.reset()

    def act(self, t_s, readings, estimates):
        steer, drive, brake = super().act(t_s, readings, estimates)
        gate = self.gate(readings["sensor_steer_rad"], readings, estimates)
        if gate is None or not gate.intervening or (gate.oversteer == 0 and gate.understeer == 0):
            return steer, drive, brake
        # Outer front against oversteer, inner rear against understeer (left turn: turn > 0).
        turn = gate.turn
        if gate.oversteer > 0:
            wheel, excess = (1 if turn > 0 else 0), gate.oversteer
        else:
            wheel, excess = (2 if turn > 0 else 3), gate.understeer
        channel = 2 if wheel >= 2 else wheel
        if self.phase[channel] != FREE:
            return steer, drive, brake  # ABS is in control of that wheel
        grip_nm = self.targets.peak.grip_nm(readings["sensor_mu"], readings["imu_ax_mps2"],
                                            readings["imu_ay_mps2"])[wheel]
        target = min(GAIN_NM_PER_RADPS * excess, grip_nm)
        _, wheel_nm = car_loops.brake_readings(readings)
        if target <= wheel_nm[wheel]:
            return steer, drive, brake
        state, stop = brake.state.copy(), brake.stop_nm.copy()
        state[wheel], stop[wheel] = ACTIVE_BUILD, target
        return steer, drive, car_loops.BrakeCommand(state, stop)
