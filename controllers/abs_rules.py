"""``abs-rules``: a rule-based ABS and TCS of the Bosch kind, over the scenario's driver.

ABS, per control channel (each front wheel; the rear axle as one channel, select-low: the
rear wheel with the more negative slip leads where the two differ, both rear wheels get its
valve states), switches the modulator between dump, hold and build on the wheel's
peripheral acceleration a (from its wheel-speed sensor, filtered, relative to the car's
measured acceleration) and its estimated slip ratio kappa against the threshold lambda1 of
the peak-slip map (``car_loops.SlipTargets``), the cycle of the Bosch Automotive Handbook's
ABS description:

1. a below -a: hold;
2. kappa below lambda1 (past the tyre's peak) while held: dump, as long as a stays below -a;
3. a back above -a: hold; the wheel re-accelerates (should it decelerate past -a again with
   kappa still past lambda1, dump again);
4. a above +A (a high-friction road gives the wheel back its speed fast): build while it
   stays there, then hold;
5. a back below +a (the wheel is stable and a little under-braked): stepped build (one tick
   of build, ``STEP_HOLD_TICKS`` of hold: 5-10 times slower than the first rise, as the
   handbook asks) until a falls below -a again: dump at once, without waiting for lambda1.

A wheel more than ``DEEP_MARGIN`` of slip past lambda1 for over ``DEEP_TIME_S`` is dumped
at the full rate in any phase (a wheel stuck near lock decelerates no more, so -a alone
would hold it there: a bmw320i stop on mu 0.3 spun so). A hold that lasts
``HOLD_TIMEOUT_S`` without the wheel re-accelerating (a low-friction road
where +a is not reached) dumps again if kappa is past lambda1, else steps up. A channel is
handed back to the driver (no intervention: its wheels return to the master cylinder's
torque at the build rate) when the master cylinder has no pressure, below
``END_SPEED_MPS`` (6 km/h: production units hand back at walking pace, 6-10 km/h), or once
its stepped build has reached the master cylinder's torque and stayed stable for
``REAPPLIED_S``.

Yaw-moment build-up delay (split friction): while one front wheel is under control and the
other is not, the other's brake torque may rise only ``GMA_RATE`` x Fz0 R per second above
the controlled wheel's, from the moment control began (the driver gets time to counter-steer);
it is off above ``GMA_MAX_AY_G`` of lateral acceleration (in a bend the yaw moment of the
brakes is wanted by no one, but the stop is).

TCS, per driven wheel in traction: the drive torque at the motor is taken down while kappa
is past the traction peak (faster past ``1 + TCS_FAST_MARGIN`` times it, where it is first
cut to ``TCS_CUT`` of the torque the road can take at the friction estimate and the
estimated load, R mu_hat Fz_hat) and given back
while kappa is below ``TCS_RESUME`` times the peak, never above the driver's, at rates in
units of the wheel's Fz0 R (the torque one unit of friction holds) per second.

The thresholds' sources: the phases and the slowed stepped build are the handbook's (as
reproduced in workshop training material); -a, +a, +A, the timings and rates are not
published by Bosch and are chosen, then tuned on the grid ``TUNING_GRID`` at mu 0.6
(``mjslip.lab.slip_control.tune``; the scored mu 0.3 is not in it).
"""

from __future__ import annotations

import numpy as np

from mjslip.constants import GRAVITY_MPS2
from mjslip.controllers import car_loops, register
from mjslip.controllers.driver import Driver
from mjslip.vehicle.brakes import BRAKING_MASTER_NM, BUILD, DUMP, HOLD

FREE, HOLD_1, DUMPING, HOLD_2, BUILD_FAST, HOLD_3, STEP = range(7)
MINUS_A_G = -1.2
PLUS_A_G = 1.0
PLUS_BIG_A_G = 10.0
LAMBDA1_SHARE = 1.0
"""lambda1 is the map's braking peak times this."""
DEEP_MARGIN = 0.1
DEEP_TIME_S = 0.1
"""A wheel's slip more than ``DEEP_MARGIN`` past lambda1 for longer than this is stuck near
lock: dumped at the full rate in any phase (a wheel that no longer decelerates is not seen by
-a; shorter excursions recover in the cycle)."""
STEP_HOLD_TICKS = 3
DUMP_STEP = 0.1
"""A dump lowers the wheel's torque by this share of where it began, then again while the
wheel still decelerates past -a (a 10 ms tick of the full dump rate would take most of a
low-friction wheel's torque)."""
REBUILD_SHARE = 0.9
"""The stepped build begins with a build straight to this share of the torque at the last
dump (the unit's pressure memory), then steps."""
HOLD_TIMEOUT_S = 0.05
REAPPLIED_S = 0.3
END_SPEED_MPS = 6.0 / 3.6
FILTER_TIME_S = 0.02
GMA_RATE = 1.0
GMA_MAX_AY_G = 0.4
TCS_RESUME = 0.7
TCS_FAST_MARGIN = 0.3
TCS_DOWN, TCS_DOWN_FAST, TCS_UP = 3.0, 10.0, 1.5
TCS_CUT = 0.9
"""A wheel spinning past the fast margin gets at most this share of R mu_hat Fz_hat at once."""
CHANNELS = ((0,), (1,), (2, 3))
SELECT_LOW_BAND = 0.02


@register
class AbsRules:
    name = "abs-rules"
    description = ("rule-based ABS (wheel deceleration and slip thresholds switching dump, hold "
                   "and build on the modulator, stepped build, yaw-moment build-up delay, rear "
                   "select-low) and TCS (drive torque at the motor), over the scenario's driver")
    oracle = False
    default_estimator = car_loops.DEFAULT_ESTIMATOR
    TUNING_GRID = {"minus_a_g": (-0.8, -1.2, -1.6), "lambda1_share": (1.0, 1.3),
                   "dump_step": (0.1, 0.15, 0.25), "hold_timeout_s": (0.05, 0.15)}

    def __init__(self, plan, seed: int = 0, minus_a_g: float = MINUS_A_G,
                 lambda1_share: float = LAMBDA1_SHARE, dump_step: float = DUMP_STEP,
                 hold_timeout_s: float = HOLD_TIMEOUT_S):
        car_loops.require_slip_estimates(plan, self.name)
        self.driver = Driver(plan, seed)
        p = self.params = plan.params
        self.dt = plan.control_dt_s
        self.radius = p.wheel_radius_m
        self.scale = p.static_load_n * p.wheel_radius_m
        self.minus_a = minus_a_g * GRAVITY_MPS2
        self.lambda1_share = lambda1_share
        self.dump_step, self.hold_timeout_s = dump_step, hold_timeout_s
        self.targets = car_loops.SlipTargets(p)
        self.gain = float(-np.expm1(-self.dt / FILTER_TIME_S))
        self.reset()

    def reset(self) -> None:
        self.driver.reset()
        self.speed = None  # filtered peripheral speed per wheel, m/s
        self.accel = np.zeros(4)  # filtered peripheral acceleration, m/s^2
        self.phase = [FREE] * len(CHANNELS)
        self.phase_s = np.zeros(len(CHANNELS))  # time in the phase
        self.seen_plus_a = [False] * len(CHANNELS)
        self.step_tick = [0] * len(CHANNELS)
        self.control_s = np.zeros(len(CHANNELS))  # time under control (GMA)
        self.dump_from = np.zeros(len(CHANNELS))  # wheel torque where the last dump began
        self.floor = np.zeros(len(CHANNELS))  # where this dump stops
        self.deep_s = np.zeros(len(CHANNELS))  # time deep past the peak
        self.tcs_nm = None

    def _wheel_accel(self, readings) -> np.ndarray:
        speed = np.array([readings[f"wheel_speed_{w}_radps"] for w in ("fl", "fr", "rl", "rr")])
        speed = speed * self.radius
        if self.speed is None:
            self.speed = speed
        before = self.speed
        self.speed = before + self.gain * (speed - before)
        self.accel += self.gain * ((self.speed - before) / self.dt - self.accel)
        return self.accel - readings["imu_ax_mps2"]

    def act(self, t_s, readings, estimates):
        steer, torque = self.driver.act(t_s, readings, estimates)
        limit = self.params.wheel_torque_max_nm
        torque = np.clip(torque, -limit, limit)
        slip = car_loops.slip_estimates(estimates, self.name)
        relative = self._wheel_accel(readings)
        master, wheel = car_loops.brake_readings(readings)
        traction_peak, braking_peak = self.targets(readings)
        vx = readings["sensor_vx_mps"]
        grip_nm = self.targets.peak.grip_nm(readings["sensor_mu"], readings["imu_ax_mps2"],
                                            readings["imu_ay_mps2"])
        drive = self._tcs(torque, slip, traction_peak, master, vx, grip_nm)
        state = np.full(4, np.nan)
        stop = np.full(4, np.nan)
        lambda1 = braking_peak * self.lambda1_share
        for c, wheels in enumerate(CHANNELS):
            kappa, a, lead = self._select_low(list(wheels), slip, relative)
            on = master[lead] > BRAKING_MASTER_NM and vx > END_SPEED_MPS
            valve, at = self._channel(c, a, kappa, lambda1[lead], on, wheel[lead],
                                      master[lead])
            for w in wheels:
                state[w], stop[w] = valve, at
        self._yaw_moment_delay(state, stop, wheel, master, readings)
        return steer, drive, car_loops.BrakeCommand(state, stop)

    @staticmethod
    def _select_low(wheels, slip, relative) -> tuple[float, float, int]:
        """A channel's slip ratio, acceleration and lead wheel: one wheel's own; on the rear
        axle the wheel with the more negative slip where the two differ by more than
        ``SELECT_LOW_BAND`` (split friction), else their means (the sensors' noise would
        otherwise always pick the worse-looking wheel and under-brake the axle)."""
        if len(wheels) == 1:
            return slip[wheels[0]], relative[wheels[0]], wheels[0]
        lead = wheels[int(np.argmin(slip[wheels]))]
        if abs(slip[wheels[0]] - slip[wheels[1]]) > SELECT_LOW_BAND:
            return slip[lead], relative[lead], lead
        return float(slip[wheels].mean()), float(relative[wheels].mean()), lead

    def _channel(self, c, a, kappa, lambda1, on, wheel_nm, master_nm) -> tuple[float, float]:
        """The channel's valve state this tick (NaN: no intervention) and where it stops (NaN:
        nowhere), its phase advanced."""
        phase, dt = self.phase[c], self.dt
        if not on:
            self.phase[c], self.phase_s[c], self.control_s[c] = FREE, 0.0, 0.0
            self.deep_s[c] = 0.0
            return np.nan, np.nan
        plus_a, plus_big_a = PLUS_A_G * GRAVITY_MPS2, PLUS_BIG_A_G * GRAVITY_MPS2
        past_peak = kappa < lambda1
        # Deep past the peak for a while: stuck near lock, which -a cannot see.
        self.deep_s[c] = self.deep_s[c] + dt if kappa < lambda1 - DEEP_MARGIN else 0.0
        deep = self.deep_s[c] > DEEP_TIME_S
        new = phase
        if deep:
            new = DUMPING
        elif phase == FREE:
            new = DUMPING if past_peak else HOLD_1 if a < self.minus_a else FREE
        elif phase == HOLD_1:
            new = DUMPING if past_peak else STEP if a > self.minus_a else HOLD_1
        elif phase == DUMPING:
            new = HOLD_2 if a > self.minus_a else DUMPING
        elif phase == HOLD_2:
            if a < self.minus_a and past_peak:  # still heading for lock: dump again
                new = DUMPING
            elif a > plus_big_a:
                new = BUILD_FAST
            elif self.seen_plus_a[c] and a < plus_a:
                new = STEP
            elif self.phase_s[c] > self.hold_timeout_s and a < plus_a:
                new = DUMPING if past_peak else STEP
        elif phase == BUILD_FAST:
            new = HOLD_3 if a < plus_big_a else BUILD_FAST
        elif phase == HOLD_3:
            new = DUMPING if a < self.minus_a and past_peak else STEP if a < plus_a else HOLD_3
        elif phase == STEP:
            if a < self.minus_a or past_peak:
                new = DUMPING
            elif wheel_nm >= master_nm and self.phase_s[c] > REAPPLIED_S:
                new = FREE
        if new != phase:
            self.phase[c], self.phase_s[c] = new, 0.0
            self.seen_plus_a[c] = False
            self.step_tick[c] = 0
            if new == DUMPING:
                self.dump_from[c] = wheel_nm
                self.floor[c] = wheel_nm * (1 - self.dump_step)
        else:
            self.phase_s[c] += dt
        if new == HOLD_2 and a > plus_a:
            self.seen_plus_a[c] = True
        self.control_s[c] = 0.0 if new == FREE else self.control_s[c] + dt
        if new == FREE:
            return np.nan, np.nan
        if new == DUMPING:
            if deep:
                self.floor[c] = wheel_nm * (1 - self.dump_step)
                return DUMP, np.nan
            if wheel_nm <= self.floor[c] + 1e-9:  # reached, and still past -a: further
                self.floor[c] = wheel_nm * (1 - self.dump_step)
            return DUMP, self.floor[c]
        if new == BUILD_FAST:
            return BUILD, np.nan
        if new == STEP:
            rebuilt = REBUILD_SHARE * self.dump_from[c]
            if wheel_nm < rebuilt and self.step_tick[c] == 0:
                return BUILD, rebuilt
            self.step_tick[c] += 1
            return (BUILD if self.step_tick[c] % (STEP_HOLD_TICKS + 1) == 1 else HOLD), np.nan
        return HOLD, np.nan

    def _yaw_moment_delay(self, state, stop, wheel, master, readings) -> None:
        """A front wheel not under control while the other is: its torque may rise only
        ``GMA_RATE`` Fz0 R per second above the controlled wheel's (module doc)."""
        if abs(readings["imu_ay_mps2"]) > GMA_MAX_AY_G * GRAVITY_MPS2:
            return
        for w, other in ((0, 1), (1, 0)):
            if self.phase[w] == FREE and self.phase[other] != FREE:
                cap = wheel[other] + GMA_RATE * self.scale[w] * self.control_s[other]
                if cap < master[w]:
                    state[w] = HOLD if wheel[w] >= cap else BUILD
                    stop[w] = cap

    def _tcs(self, torque, slip, peak, master, vx, grip_nm) -> np.ndarray:
        """The drive torques after traction control (module doc)."""
        traction = (torque > 0) & self.params.driven & (master <= BRAKING_MASTER_NM)
        if self.tcs_nm is None or vx <= car_loops.MIN_SPEED_MPS:
            self.tcs_nm = torque.copy()
        spinning = slip > peak * (1 + TCS_FAST_MARGIN)
        # A wheel spinning up is cut at once to what the road can take (the engine
        # intervention's first step), then regulated.
        self.tcs_nm = np.where(spinning, np.minimum(self.tcs_nm, TCS_CUT * grip_nm), self.tcs_nm)
        rate = np.where(spinning, -TCS_DOWN_FAST,
                        np.where(slip > peak, -TCS_DOWN,
                                 np.where(slip < TCS_RESUME * peak, TCS_UP, 0.0)))
        self.tcs_nm = np.clip(self.tcs_nm + rate * self.scale * self.dt, 0.0,
                              np.maximum(torque, 0.0))
        return np.where(traction, self.tcs_nm, torque)
