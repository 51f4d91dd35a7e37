"""``narma-l2``: NARMA-L2 slip control on each wheel, over the scenario's driver.

The loops, targets and the way the law's torque meets the driver's are ``car_loops``'; the
models are ``NarmaL2`` directories identified by ``mjslip controller identify``
(``mjslip.lab.slip_control.identify``), one per loop and vehicle, shipped in
``controllers/models/narma-l2-VEHICLE/LOOP/``, or in the plan's own directory of them
(``RunPlan.controller_models``). A loop with no identified model passes the driver's
command.

Both slip loops are ``WheelLaw``s: d ticks ahead on each wheel's slip velocity (d chosen by
the closed loop, ``identify.choose_horizon``), the input the torque
the wheel had over the tick (identified on that actuator: the model's record says
``plant: motor`` or ``modulator``; another is refused), a reference part of the way to the
peak-slip target, the model's own prediction error as integral action:

- traction (``TractionLaw``, the driven wheels at the motor, through the drive's lag): it
  only takes drive torque away;
- braking (``BrakeLaw``, all four wheels through the modulator, while the driver brakes),
  with a hold rule at walking pace.

The steering is the driver's; the stability law's counter-steer (``narma_yaw``), off unless
the controller is built with ``counter_steer_rad_per_radps``, is returned apart from it, as
``act``'s fourth element.
"""

from __future__ import annotations

import collections
from pathlib import Path

import numpy as np

from mjslip.controllers import car_loops, register
from mjslip.controllers.driver import Driver
from mjslip.controllers.narma_l2 import NarmaL2, compiled, vehicle_dir
from mjslip.errors import UserError
from mjslip.vehicle.brakes import BRAKING_MASTER_NM, BrakeCommand

SLIP_LOOPS = ("traction", "braking")
PLANTS = {"braking": "modulator", "traction": "motor"}
"""What each slip loop is identified on: the actuator whose applied torque is its input
(the model's ``record["plant"]``)."""
SLIP_SPEED_FLOOR_MPS = 0.5
"""The slip loops' output is kappa max(vx, this): the slip velocity, floored at rest."""


def load_loops(directory: Path, params) -> dict[str, NarmaL2]:
    """The identified loops in a directory (missing ones left out), checked against the car."""
    from mjslip.estimators import car_of  # the record the estimators' model directories keep

    loops = {}
    for loop in SLIP_LOOPS:
        if (directory / loop).is_dir():
            model = NarmaL2.load(directory / loop)
            trained_for = model.record.get("car")
            if trained_for is not None and trained_for != car_of(params):
                raise UserError(f"{directory / loop}: identified for another car; identify it "
                                "on sweeps of this vehicle (mjslip controller identify)")
            loops[loop] = model
    return loops


class WheelLaw:
    """A slip loop on B wheels at once: a ``NarmaL2`` d ticks ahead on the slip velocity.

    Plant: each wheel's slip velocity y = kappa max(vx, 0.5) (m/s: its one-tick response to
    the wheel's torque has a gain near dt R / I at every speed, where the slip ratio's grows
    as 1 / vx), driven by u, the torque the wheel had over the tick per its estimated
    R Fz_hat (``SIGN`` times it: brake torque negative, drive torque positive);
    phi = [y(k), y(k-1), u(k-1), vx], u(k-1) what the actuator gave over the last tick;
    y(k+d) = f + g u(k), d ticks ahead (identified in the plain form: the u(k+1) .. of the
    data are the actuator's, close to u(k)); which d a loop runs is chosen by its closed loop
    (``identify.choose_horizon``, d of 1 or 2).

    The law, per wheel: u(k) = (y_ref - f - e) / g, where

    - y_ref = y + (1 - (1 - ``REFERENCE_SHARE``)^d) (r - y): ``REFERENCE_SHARE`` of the way
      to the peak-slip target r a tick (the plain one-tick demand is close to bang-bang
      through the actuator's rates), compounded over the d ticks;
    - e is the model's d-step prediction error (the prediction made d ticks ago, with the
      mean of the inputs the wheel had since), low-passed with gain ``ERROR_GAIN`` a
      tick: near the tyre's peak the wheel moves more per N m than the smooth network
      says, and this term gives the law the integral action a fixed model lacks;
    - the torque rises at most ``STEP_GRIP`` R Fz_hat a tick from what the wheel has (about
      60 N m on the default car's front wheels, about half the modulator's build rate: the
      law's torque is then what the wheel gets, not a rate-limited approximation of it) and
      falls at most ``FALL_GRIP`` R Fz_hat (each loop's: braking 0.05, as it rises; traction
      0.2). A faster fall than rise on the brake made the law limit-cycle: a sawtooth of a
      slow build and a one-tick drop, about 20 Hz on the bmw320i on mu 0.3 (the force
      dipping to 0.7 mu Fz each cycle). (Steps in units of R mu_hat Fz_hat instead, the same
      law on every road, made the first cycle's dump on mu 0.3 too slow: locks of
      0.13-0.18 s.)
    - a wheel whose slip velocity is outside the model's ``y_limits`` (deep past the peak:
      running to lock or spin) is let off at ``RELEASE_GRIP`` until it is back inside (the
      network extrapolated there asked for more brake on a locking wheel), as ABS dumps.

    The values were chosen on the loop's scenario at mu 0.6 (seeds 0-2; mu 0.3, the scored
    road, not used): the table on docs/control.md; the fall rates by
    ``python3 -m mjslip.lab.slip_control.tune narma-l2`` (``NarmaL2Car.TUNING_GRID``)."""

    SIGN = -1.0
    NAME = "braking"
    REFERENCE_SHARE: float  # each loop's own
    ERROR_GAIN: float
    STEP_GRIP = 0.05
    FALL_GRIP: float  # each loop's own
    RELEASE_GRIP = 0.2

    def __init__(self, model: NarmaL2, params, wheels: np.ndarray):
        from mjslip.vehicle.peak_slip import PeakSlip
        if model.record.get("plant") != PLANTS[self.NAME]:
            raise UserError(f"narma-l2 {self.NAME}: the model is identified on another "
                            f"actuator path ({model.record.get('plant', 'the commands')!r}); "
                            f"identify it with `mjslip controller identify` on random-slip "
                            f"sweeps")
        if model.n_u != 1 or model.n_w != 1:
            raise UserError(f"narma-l2 {self.NAME}: the model has n_u={model.n_u}, "
                            f"n_w={model.n_w}; the law needs n_u=1 and the speed as w")
        self.model, self.peak, self.wheels = model, PeakSlip(params), wheels
        share = self.REFERENCE_SHARE  # compounded over d ticks (exact at d = 1)
        self.share = sum(share * (1.0 - share) ** i for i in range(model.d))
        self.radius = params.wheel_radius_m
        self.min_speed_mps = float(model.record.get("speed_range_mps", [0.0])[0])
        self.fall_grip = self.FALL_GRIP
        self.reset()

    def reset(self) -> None:
        self.y = np.zeros((len(self.wheels), self.model.n_y))
        # f and g (the model's, without e) of the last d ticks, and the inputs the wheel had
        # over them; the oldest first.
        self.predicted = collections.deque()
        self.inputs = collections.deque(maxlen=self.model.d)
        self.error = np.zeros(len(self.wheels))

    def torque_nm(self, slip, target, readings, applied_nm) -> np.ndarray:
        """Each of the law's wheels' torque magnitude for the coming tick, N m (>= 0), from
        the slip estimates and targets (all four wheels) and the torque magnitude each wheel
        had over the last tick (``applied_nm``, its wheels)."""
        vx = readings["sensor_vx_mps"]
        v = max(vx, SLIP_SPEED_FLOOR_MPS)
        self.y[:, :-1] = self.y[:, 1:]
        self.y[:, -1] = slip[self.wheels] * v
        grip = self.radius * self.peak.estimated_loads(readings["imu_ax_mps2"],
                                                       readings["imu_ay_mps2"])[self.wheels]
        u_now = self.SIGN * applied_nm / grip
        self.inputs.append(u_now)
        if len(self.predicted) == self.model.d:
            f, g = self.predicted.popleft()
            u_mean = sum(self.inputs) / self.model.d
            self.error += self.ERROR_GAIN * (self.y[:, -1] - (f + g * u_mean) - self.error)
        # The law in one compiled call (``narma_pass.wheel_law_rows``); past the identified
        # range the wheel is deep past the peak (running to lock or spin): the model does not
        # hold there, the wheel is let off.
        n = len(self.wheels)
        f, g, torque = np.empty(n), np.empty(n), np.empty(n)
        w1, vec = self.model.folded()
        compiled().wheel_law_rows(
            self.y, u_now[:, None], np.full((n, 1), vx), w1, vec, target[self.wheels] * v,
            self.share, self.error, grip, np.asarray(applied_nm, dtype=np.float64), self.SIGN,
            self.STEP_GRIP, self.fall_grip, self.RELEASE_GRIP, f, g, torque)
        self.predicted.append((f, g))
        return torque


class BrakeLaw(WheelLaw):
    """The braking loop on all four wheels through the modulator (``WheelLaw``), with a rule
    at walking pace: below ``HOLD_SPEED_MPS`` (or the lowest identified speed, if higher)
    each wheel's brake torque is held at ``HOLD_SHARE`` of its mean over the last
    ``MEAN_S`` of control, to the end of the stop. The slip estimate's tick-to-tick noise
    there (0.024 at 2-5 m/s) exceeds the band the law works in; the cycle's mean sits at
    the force peak, and 10 % below it the wheel stays on the stable side of the curve while
    the car slows (a hand-back at full pedal locks the wheels for the rest of the stop;
    holding the last tick's torque holds one sample of the cycle, often past the peak). A
    wheel whose estimated slip passes ``HOLD_LOCK_SLIP`` while held (the load shifts as the
    car comes to rest) has its held torque multiplied by ``HOLD_RELEASE`` each tick until
    it turns again."""

    REFERENCE_SHARE = 0.2
    ERROR_GAIN = 0.2
    FALL_GRIP = 0.05
    HOLD_SPEED_MPS = 3.0
    HOLD_SHARE = 0.9
    MEAN_S = 0.25
    HOLD_LOCK_SLIP = -0.3
    HOLD_RELEASE = 0.8

    def __init__(self, model: NarmaL2, params, dt: float):
        super().__init__(model, params, np.arange(4))
        self.hold_speed_mps = max(self.HOLD_SPEED_MPS, self.min_speed_mps)
        self.mean_gain = min(1.0, dt / self.MEAN_S)

    def reset(self) -> None:
        super().reset()
        self.held = None
        self.mean_nm = None
        self.active = False  # whether it has run since the reset

    def brake_nm(self, slip, target, readings, wheel) -> np.ndarray:
        """Each wheel's brake torque to ask of the modulator, N m (>= 0; the caller bounds it
        by the master cylinder's). ``wheel``: the brake torque each wheel had over the last
        tick (the brake readings)."""
        self.active = True
        if readings["sensor_vx_mps"] <= self.hold_speed_mps:
            if self.held is None:
                self.held = self.HOLD_SHARE * (wheel if self.mean_nm is None else self.mean_nm)
            # A wheel running to lock under its held torque is let off until it turns again.
            self.held = np.where(slip < self.HOLD_LOCK_SLIP, self.HOLD_RELEASE * self.held,
                                 self.held)
            return self.held
        self.held = None
        self.mean_nm = (wheel.copy() if self.mean_nm is None
                        else self.mean_nm + self.mean_gain * (wheel - self.mean_nm))
        return self.torque_nm(slip, target, readings, wheel)


class TractionLaw(WheelLaw):
    """The traction loop on the driven wheels at the motor (``WheelLaw``): the law's torque is
    the drive torque the wheel is to have over the tick; the motor's command that gives it
    through the drive's first-order lag (``Timing.drive_lag_s``: the ECU's model of its
    motor, which also tracks the applied torque the law reads) is
    T_cmd = T_prev + (T_law - T_prev) / lag_gain, never above the driver's nor below 0.
    Below the lowest identified speed the driver's torque passes."""

    SIGN = 1.0
    NAME = "traction"
    REFERENCE_SHARE = 0.1
    ERROR_GAIN = 0.1
    FALL_GRIP = 0.2

    def __init__(self, model: NarmaL2, params, dt: float, drive_lag_s: float):
        from mjslip.vehicle.timing import lag_gain
        super().__init__(model, params, np.flatnonzero(params.driven))
        self.lag = lag_gain(drive_lag_s, dt)

    def reset(self) -> None:
        super().reset()
        self.applied = np.zeros(len(self.wheels))

    def drive_nm(self, slip, target, readings, driver_nm: np.ndarray) -> np.ndarray:
        """The motor's command on the law's wheels (N m) under the driver's ``driver_nm``."""
        driver = np.maximum(driver_nm[self.wheels], 0.0)
        if readings["sensor_vx_mps"] > self.min_speed_mps:
            law = self.torque_nm(slip, target, readings, self.applied)
            command = self.applied + (law - self.applied) / self.lag
            command = np.minimum(np.maximum(command, 0.0), driver)
        else:
            command = driver
        self.applied += self.lag * (command - self.applied)
        return command


@register
class NarmaL2Car:
    name = "narma-l2"
    description = ("NARMA-L2 slip control per wheel on the estimator's slip ratios (traction at "
                   "the motor, braking on the modulator) and NARMA-L2 stability control by "
                   "single-wheel braking (identified per vehicle), over the scenario's driver")
    oracle = False
    default_estimator = car_loops.DEFAULT_ESTIMATOR

    TUNING_GRID = {"brake_fall_grip": (0.2, 0.1, 0.05, 0.03), "traction_fall_grip": (0.2, 0.05)}
    """``python3 -m mjslip.lab.slip_control.tune narma-l2``: each slip loop's fall rate
    (``WheelLaw``), on the protocol below."""
    TUNING_PROTOCOL = {"brake_speeds_kmh": (60.0, 80.0, 100.0), "seeds": (0, 1, 2),
                       "lock_limit_s": 0.1}

    def __init__(self, plan, seed: int = 0, counter_steer_rad_per_radps: float = 0.0,
                 brake_fall_grip: float | None = None, traction_fall_grip: float | None = None):
        from mjslip.controllers import narma_yaw
        car_loops.require_slip_estimates(plan, self.name)
        self.driver = Driver(plan, seed)
        p = self.params = plan.params
        directory = vehicle_dir(plan.scenario.vehicle, plan.controller_models)
        if not directory.is_dir():
            raise UserError(f"controller narma-l2: no identified loops for vehicle "
                            f"{plan.scenario.vehicle!r} ({directory}); identify them with "
                            "`mjslip controller identify`")
        self.loops = load_loops(directory, p)
        self.traction = (TractionLaw(self.loops["traction"], p, plan.control_dt_s,
                                     plan.scenario.sim.timing.effective().drive_lag_s)
                         if "traction" in self.loops else None)
        self.braking = (BrakeLaw(self.loops["braking"], p, plan.control_dt_s)
                        if "braking" in self.loops else None)
        for law, fall in ((self.traction, traction_fall_grip), (self.braking, brake_fall_grip)):
            if law is not None and fall is not None:
                law.fall_grip = float(fall)
        self.stability = None
        if (directory / narma_yaw.LOOP).is_dir():
            model = narma_yaw.load_model(directory / narma_yaw.LOOP, p)
            self.stability = narma_yaw.YawMomentLaw(p, plan.control_dt_s, model,
                                                    counter_steer_rad_per_radps)
        self.targets = car_loops.SlipTargets(p)
        self.reset()

    def reset(self) -> None:
        self.driver.reset()
        for law in (self.traction, self.braking, self.stability):
            if law is not None:
                law.reset()

    def act(self, t_s, readings, estimates):
        steer, torque = self.driver.act(t_s, readings, estimates)
        slip = car_loops.slip_estimates(estimates, self.name)
        limit = self.params.wheel_torque_max_nm  # minimum(maximum()): np.clip is slower
        torque = np.minimum(np.maximum(torque, -limit), limit)
        master, wheel_brake = car_loops.brake_readings(readings)
        braking = master > BRAKING_MASTER_NM
        traction_target, braking_target = self.targets(readings)
        law = self.traction
        if law is not None:  # it only takes drive torque away, never brakes
            driver = np.where(braking, 0.0, np.maximum(torque, 0.0))
            drive = law.drive_nm(slip, traction_target, readings, driver)
            torque = torque.copy()
            torque[law.wheels] = np.where(driver[law.wheels] > 0, drive,
                                          torque[law.wheels])
        brake_nm, intervene = master.copy(), np.zeros(4, bool)
        if self.braking is not None:
            if braking.any():
                brake_nm = np.minimum(np.maximum(self.braking.brake_nm(
                    slip, braking_target, readings, wheel_brake), 0.0), master)
                intervene = braking & (brake_nm < master)
            elif self.braking.active:
                self.braking.reset()
        pumped = np.zeros(4, bool)  # the stability law's wheel, where braking does not act
        assist = 0.0
        if self.stability is not None:
            yaw = self.stability.step(readings, estimates,
                                      self.stability.reference_steer(steer, readings), master,
                                      wheel_brake)
            pumped = yaw.intervene & ~intervene
            assist = yaw.steer_assist_rad
        if not (intervene | pumped).any():
            return steer, torque, None, assist
        command = car_loops.brake_command(brake_nm, intervene, readings)
        if pumped.any():
            pump = BrakeCommand.toward(np.where(pumped, yaw.brake_nm, np.nan), wheel_brake,
                                       active=True)
            command = BrakeCommand(np.where(pumped, pump.state, command.state),
                                   np.where(pumped, pump.stop_nm, command.stop_nm))
        return steer, torque, command, assist
