"""``driver``: the scenario's own reference, as a test driver would run it.

An open-loop scenario (``reference.kind = "open-loop"``) gets the
``OpenLoopDriver`` (PI speed hold, the scenario's steering programme, its
random torque excitation); a path scenario gets the ``PathFollower``
(Stanley + curvature feedforward) on the plan's reference path, or the
``OvertakingDriver`` when the scenario asks to overtake; it knows its pose
sensor's latency and update period (``sim.timing``) and dead-reckons the
pose over them. It reads sensors only: no slip control, no ABS.
"""

from __future__ import annotations

from mjslip.controllers import register
from mjslip.controllers.open_loop import OpenLoopDriver
from mjslip.controllers.path_follower import OvertakingDriver, PathFollower


def _build(plan):
    ref = plan.scenario.reference
    p, dt = plan.params, plan.control_dt_s
    pedals = (ref.full_drive_from_s, ref.full_brake_from_s)
    if ref.kind == "path":
        timing = plan.scenario.sim.timing.effective()
        age = timing.pose_latency_s + 0.5 * max(1.0 / timing.pose_rate_hz - dt, 0.0)
        kw = dict(ay_max_g=ref.ay_max_g, coast_from_x_m=ref.coast_from_x_m, pedals=pedals,
                  pose_age_s=age, mu=plan.scenario.road.mu)
        if ref.overtake:
            road = plan.scenario.road
            return OvertakingDriver(p, dt, plan.reference_path, road.lane_width_m, road.lanes,
                                    ref.lane, plan.traffic, plan.speed_profile, **kw)
        return PathFollower(p, dt, plan.reference_path, plan.speed_profile, **kw)
    return OpenLoopDriver(p, dt, plan.speed_profile, plan.steer, ref.coast_from_x_m,
                          plan.torque_excitation, pedals)


@register
class Driver:
    name = "driver"
    description = ("the scenario's reference: open-loop steering with PI speed hold, or path "
                   "following (Stanley + feedforward, overtaking); sensors only, no slip control")
    oracle = False

    def __init__(self, plan, seed: int = 0):
        self._driver = _build(plan)

    def reset(self) -> None:
        self._driver.reset()

    def act(self, t_s, readings, estimates):
        return self._driver.act(t_s, readings, estimates)
