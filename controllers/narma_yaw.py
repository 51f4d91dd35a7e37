"""Stability control by NARMA-L2 through the brake modulator: ``YawMomentLaw``, and the
``narma-esc`` controller that runs it over the scenario's driver (no ABS).

The law keeps ``esc-rules``' structure, its ``StabilityGate``: the yaw-rate reference (the
measured steer through the single-track model, a lag, the friction bound), the oversteer
and understeer deadbands, the sideslip phase-plane gate, the exit timing and the minimum
speed. Below the thresholds it does nothing: no brake command, no counter-steer, so the run
is the driver's. Past them the brake torque comes from a NARMA-L2 model of the car's yaw
response (``mjslip.lab.yaw_moment``: y(k+d) = f(phi) + g(phi) u(k), y the gyro's yaw rate,
u the brake torque of the left wheels less the right ones, w = [vx, steer, mu_hat, rear])
instead of a fixed gain:

- oversteer (the yaw error or the phase plane past its gate): the outer front wheel, braked
  toward the yaw rate at the deadband's edge, turn r* = min(turn r_ref + deadband, turn r - phase excess) (the phase plane's excess is
  in rad/s of beta_dot = ay / v - r: taking it off the yaw rate stops the sideslip growing);
  production ESC brings the error back inside its deadband, not to zero;
- understeer: the inner rear wheel, r* = r_ref - turn (understeer deadband);
- the law asks the model for the yaw rate a tick on the way to r*, along the reference's
  own lag (``REFERENCE_TIME_S``: r + (1 - exp(-dt / 0.15)) (r* - r)), not for r* itself: the
  one-tick inverse of a yaw error is a demand the pump meets only at its build rate, up to
  the grip bound, whatever the error's size (it braked 2-3 times esc-rules' impulse once
  past a threshold in a lane change, and the car left the path);
- the model's input is inverted, u = (r_next - f) / g, read as the chosen wheel's torque
  (u on a right wheel is minus its torque), bounded to 0 .. R mu_hat Fz_hat as esc-rules
  bounds it, and handed to the modulator as an active build
  (``BrakeCommand.toward(..., active=True)``). The modulator can build, hold, or let go to
  the master cylinder's (``BrakeCommand.toward``), not lower an active pressure part way,
  so a smaller request holds the wheel until it is below ``RELEASE_SHARE`` of what the
  wheel has, and then lets it go;
- with both errors back inside their thresholds it asks for nothing (the wheel goes back to
  the master cylinder's), as esc-rules does; the gate's exit time only decides when the
  intervention is over;
- counter-steer, in oversteer only, ``counter_steer_rad_per_radps`` times the oversteer
  excess against the turn, at most ``COUNTER_STEER_MAX_RAD``: returned apart from the
  driver's steer (the controller's steer output stays the driver's command; 0 by default).
  ``narma-esc`` and ``narma-l2`` pass it as ``act``'s fourth element: the loop adds it at
  the road wheels and logs it as ``steer_assist_rad``. Their constructors take the gain
  (``counter_steer_rad_per_radps``; a run by name builds them with 0, so today's runs do
  not counter-steer).

d = 1: with the one-tick goal r* itself (before the lag above), d = 1, 2 and 3 gave the
same FMVSS 126 figures (the series' worst ratios and displacement to the printed digit),
and d = 10 or 20 no better ISO 3888-2 runs: the pump's build rate (52 N m a tick on a front
wheel) was below what any of these inverses asked once past a threshold, and d = 1 has the
smallest prediction error. The reference is read from the
steer passed in: ``reference_steer`` gives the measured road-wheel angle, as esc-rules reads
it, while the gain is 0, and the driver's command (the steering-wheel angle an ECU reads)
when the law counter-steers, since the measured angle would include the law's own.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from mjslip.controllers import register
from mjslip.controllers.driver import Driver
from mjslip.controllers.esc_rules import StabilityGate
from mjslip.controllers.narma_l2 import NarmaL2, vehicle_dir
from mjslip.errors import UserError
from mjslip.vehicle.brakes import BrakeCommand

LOOP = "yaw-moment"
PLANT = "modulator single-wheel brake"
"""What the model must be identified on (``record["plant"]``; ``mjslip.lab.yaw_moment``)."""
RELEASE_SHARE = 0.5
COUNTER_STEER_MAX_RAD = 0.05
LEFT = np.array([1.0, -1.0, 1.0, -1.0])
OUTER_FRONT = {1.0: 1, -1.0: 0}
INNER_REAR = {1.0: 2, -1.0: 3}


class YawCommand(NamedTuple):
    """One tick of the law."""

    brake_nm: np.ndarray
    """Per wheel (fl fr rl rr) the brake torque to build or hold by the pump, N m (NaN where
    not intervened; 0 on an intervened wheel: let it go to the master cylinder's)."""
    intervene: np.ndarray
    """Per wheel, whether the law acts on it (at most one wheel)."""
    steer_assist_rad: float
    """Counter-steer to add to the driver's road-wheel angle, rad (0 but in oversteer)."""


NOTHING = YawCommand(np.full(4, np.nan), np.zeros(4, bool), 0.0)


def load_model(directory, params) -> NarmaL2:
    """The yaw-moment model in ``directory``, refused if identified for another car or on
    another plant."""
    from mjslip.estimators import car_of  # the record the estimators' model directories keep

    directory = Path(directory)
    if not directory.is_dir():
        raise UserError(f"{directory}: no yaw-moment model; identify one with `mjslip "
                        "controller identify narma-esc SWEEP --out DIR` on random-yaw sweeps")
    model = NarmaL2.load(directory)
    if model.record.get("car") != car_of(params):
        raise UserError(f"{directory}: identified for another car; identify it on sweeps of "
                        "this vehicle (mjslip controller identify narma-esc)")
    if model.record.get("plant") != PLANT:
        raise UserError(f"{directory}: identified on {model.record.get('plant')!r}, not on "
                        f"the {PLANT!r}")
    return model


def plant_input(wheel_nm: np.ndarray) -> float:
    """The model's input of the wheels' brake torques: left less right, N m."""
    return float(np.asarray(wheel_nm) @ LEFT)


class YawMomentLaw:
    """The module doc's law, one tick at a time (``step``)."""

    GOAL_SHARE = None
    """The share of the way to r* the law asks for a tick; None: the reference's own lag,
    1 - exp(-dt / ``REFERENCE_TIME_S``)."""

    def __init__(self, params, dt_s: float, model: NarmaL2,
                 counter_steer_rad_per_radps: float = 0.0):
        from mjslip.vehicle.peak_slip import PeakSlip  # compiled: when a run needs it
        if model.n_w != 4:
            raise UserError(f"yaw-moment law: the model has {model.n_w} exogenous inputs; "
                            "needed: vx, steer, mu, rear (mjslip.lab.yaw_moment)")
        self.model, self.peak = model, PeakSlip(params)
        self.gate = StabilityGate(params, dt_s)
        self.share = self.gate.ref_gain if self.GOAL_SHARE is None else self.GOAL_SHARE
        self.counter_steer = float(counter_steer_rad_per_radps)
        self.reset()

    def reset(self) -> None:
        self.gate.reset()
        self.y = np.zeros((1, self.model.n_y))
        self.u = np.zeros((1, self.model.n_u))
        self.w = np.zeros((1, 4))
        self.mode = None  # "over" or "under" while intervening

    def reference_steer(self, driver_steer_rad: float, readings) -> float:
        """The steer ``step`` should read (module doc): the measured road-wheel angle without
        counter-steer, the driver's command with it."""
        return driver_steer_rad if self.counter_steer else readings["sensor_steer_rad"]

    def step(self, readings, estimates, steer_rad: float, master_nm: np.ndarray,
             wheel_nm: np.ndarray) -> YawCommand:
        """This tick's command from the sensor readings, the estimates (``beta_hat_rad``),
        the driver's steer (rad, road wheels) and the brake readings (each wheel's master
        cylinder torque and brake torque, N m: ``car_loops.brake_readings``)."""
        r = readings["imu_yaw_rate_radps"]
        self.y[0, :-1] = self.y[0, 1:]
        self.y[0, -1] = r
        if self.model.n_u:
            self.u[0, :-1] = self.u[0, 1:]
            self.u[0, -1] = plant_input(wheel_nm)
        gate = self.gate(steer_rad, readings, estimates)
        if gate is None or not gate.intervening or (gate.oversteer == 0
                                                    and gate.understeer == 0):
            self.mode = None  # inside every threshold: the wheel goes back to the driver's
            return NOTHING
        self.mode = "over" if gate.oversteer > 0 else "under"
        turn = gate.turn
        if self.mode == "over":
            wheel = OUTER_FRONT[turn]
            r_goal = turn * min(turn * gate.r_ref + gate.deadband, turn * r - gate.phase)
        else:
            wheel = INNER_REAR[turn]
            r_goal = gate.r_ref - turn * gate.understeer_deadband
        self.w[0] = (readings["sensor_vx_mps"], steer_rad, readings["sensor_mu"],
                     1.0 if self.mode == "under" else 0.0)
        # Toward the edge along the reference's own lag, not in one tick (module doc).
        r_goal = r + self.share * (r_goal - r)
        u = float(self.model.control_batch(self.y, self.u, self.w, r_goal)[0])
        grip = self.peak.grip_nm(readings["sensor_mu"], readings["imu_ax_mps2"],
                                 readings["imu_ay_mps2"])[wheel]
        torque = min(max(LEFT[wheel] * u, 0.0), grip)
        present = wheel_nm[wheel]
        brake = np.full(4, np.nan)
        intervene = np.zeros(4, bool)
        if torque > master_nm[wheel] or present > master_nm[wheel]:
            intervene[wheel] = True
            brake[wheel] = (0.0 if torque < RELEASE_SHARE * present
                            else max(torque, present))
        assist = 0.0
        if self.mode == "over" and gate.oversteer > 0:
            assist = -turn * min(self.counter_steer * gate.oversteer, COUNTER_STEER_MAX_RAD)
        return YawCommand(brake, intervene, assist)


def brake_command(command: YawCommand, wheel_nm: np.ndarray) -> BrakeCommand | None:
    """The modulator's command of a ``YawCommand`` (None where it intervenes on no wheel)."""
    if not command.intervene.any():
        return None
    return BrakeCommand.toward(np.where(command.intervene, command.brake_nm, np.nan),
                               wheel_nm, active=True)


@register
class NarmaEsc:
    name = "narma-esc"
    description = ("stability control with esc-rules' thresholds whose single-wheel brake "
                   "torque comes from a NARMA-L2 model of the yaw response (identified per "
                   "vehicle), over the scenario's driver; no ABS, no counter-steer by "
                   "default")
    oracle = False
    default_estimator = "default"

    def __init__(self, plan, seed: int = 0, counter_steer_rad_per_radps: float = 0.0):
        from mjslip.controllers import car_loops
        self.brake_readings = car_loops.brake_readings
        self.driver = Driver(plan, seed)
        model = load_model(vehicle_dir(plan.scenario.vehicle, plan.controller_models) / LOOP,
                           plan.params)
        self.law = YawMomentLaw(plan.params, plan.control_dt_s, model,
                                counter_steer_rad_per_radps)

    def reset(self) -> None:
        self.driver.reset()
        self.law.reset()

    def act(self, t_s, readings, estimates):
        steer, torque = self.driver.act(t_s, readings, estimates)
        master, wheel = self.brake_readings(readings)
        command = self.law.step(readings, estimates, self.law.reference_steer(steer, readings),
                                master, wheel)
        return steer, torque, brake_command(command, wheel), command.steer_assist_rad
