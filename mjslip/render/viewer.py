"""The dm_control viewer on the video's scene, live or played back (see ``mjslip.render``)."""

from __future__ import annotations

import math

import mujoco

from mjslip.render.scene import CHASE_DISTANCE_M, add_car_shadow, add_traffic, tune_model
from mjslip.runs.plan import RunPlan

# --- the viewer ----------------------------------------------------------------------------

def view(plan: RunPlan, width: int = 1024, height: int = 768) -> None:
    """The dm_control viewer on ``plan`` (made with ``visual_edit``), the plan's controller as
    its policy: it opens running, on a camera tracking the car from behind (drag to turn it,
    Esc for the free camera, [ and ] for the model's cameras), traffic drawn as in the video."""
    from mjslip import env as env_mod
    environment = env_mod.build(plan)
    policy = env_mod.controller_policy(environment)
    task = environment.task

    def car_pose():
        car = environment.physics.car
        x, y, _ = car.position_m()
        return float(x), float(y), car.yaw_rad()

    launch_viewer(plan, environment, policy, car_pose, lambda: task.k * task.control_dt_s,
                  width, height)


def launch_viewer(plan: RunPlan, environment, policy, car_pose, time_s, width: int = 1024,
                  height: int = 768) -> None:
    """The viewer application on an environment of ``plan``'s world (a live run, or a
    recording played back: ``mjslip.replay``); ``car_pose() -> (x, y, yaw)`` and
    ``time_s()`` place the car's shadow and the traffic each frame."""
    tune_model(plan.world.model)
    from dm_control.viewer import application  # after the environment chose the GL backend
    model = plan.world.model
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    yaw_deg = math.degrees(plan.start_pose[2])

    def scene_callback(_model, _data, scene) -> None:
        scene = getattr(scene, "ptr", scene)
        x, y, yaw = car_pose()
        add_car_shadow(scene, x, y, yaw)
        add_traffic(scene, plan, time_s())

    class App(application.Application):
        def __init__(self):
            super().__init__(title=f"mjslip view: {plan.name}", width=width, height=height)
            self._viewer._scene_callback = scene_callback
            self._pause_subject.toggle()  # open running

        def _perform_deferred_reload(self, params):
            super()._perform_deferred_reload(params)
            free = self._viewer._free_camera
            free._tracked_body_idx = chassis
            free._update_camera_mode()
            cam = self._viewer.camera._camera
            cam.distance, cam.elevation, cam.azimuth = CHASE_DISTANCE_M + 3, -15.0, yaw_deg

    App().launch(environment, policy=policy)
