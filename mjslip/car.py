"""The simulated car: the one module that knows MuJoCo indices.

``CarPhysics`` owns an ``MjData`` for a ``World`` and offers named, vectorised
accessors (wheel order fl, fr, rl, rr) plus the physics step with the tyre
model. Everything else asks it by name.

One physics step is ``mj_step1`` (kinematics, velocities, contacts and
velocity sensors of the current state), the tyre model (carcass deflection
updated from the new velocities, then forces from it), ``mj_step2``
(constraint solve with the tyre forces, acceleration sensors, integration).
Updating the deflection after the velocity makes the wheel-spin/tyre-spring
pair symplectic-Euler, stable at the default 2 ms step. Fz and mu come from
the contact sensors of the previous step (a one-step lag of the load).

After ``step`` the derived arrays (site poses, sensors, tyre forces) describe
one consistent state: the one at ``data.time - timestep``, the start of the
step just taken. ``snapshot_time_s`` says so.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjslip.native import mj_step1, mj_step2, njit
from mjslip.params import WHEELS, VehicleParams, vehicle_params
from mjslip.tyre import TyreParams, rolling_resistance_moment, transient_step
from mjslip.world import World


def _block(model: mujoco.MjModel, names: list[str], dim: int) -> slice:
    """The contiguous sensordata slice of the named sensors, in this order."""
    adr = [int(model.sensor(n).adr[0]) for n in names]
    if adr != list(range(adr[0], adr[0] + dim * len(names), dim)):
        raise RuntimeError(f"sensors {names} are not contiguous in sensordata")
    return slice(adr[0], adr[0] + dim * len(names))


def _stride(ids: list[int]) -> slice:
    step = ids[1] - ids[0]
    if ids != list(range(ids[0], ids[0] + step * len(ids), step)):
        raise RuntimeError(f"ids {ids} are not evenly spaced")
    return slice(ids[0], ids[-1] + 1, step)


class CarPhysics:
    """Named access to the car in a world, and the physics step with tyres."""

    def __init__(self, world: World, params: VehicleParams | None = None):
        self.world = world
        self.model = m = world.model
        self.data = d = mujoco.MjData(m)
        self.params = params or vehicle_params(m)
        self.timestep_s = float(m.opt.timestep)
        self.radius_m = self.params.wheel_radius_m
        n_surfaces = len(world.surfaces)

        sd = d.sensordata
        self._acc = sd[_block(m, ["imu_acc"], 3)]
        self._gyro = sd[_block(m, ["imu_gyro"], 3)]
        self._cm_vel = sd[_block(m, ["cm_vel"], 3)]
        self._hub_vel = sd[_block(m, [f"{w}_hub_vel" for w in WHEELS], 3)].reshape(4, 3)
        self._spin = sd[_block(m, [f"{w}_wheel_speed" for w in WHEELS], 1)]
        self._steer = sd[_block(m, ["fl_steer_angle", "fr_steer_angle"], 1)]
        contact = sd[_block(m, [f"{w}_on_surface_{k}" for w in WHEELS for k in range(n_surfaces)],
                            4)]
        self._contact = contact.reshape(4, n_surfaces, 4)  # (found, force xyz) per wheel, surface

        hub_sites = _stride([m.site(f"{w}_hub").id for w in WHEELS])
        self._hub_xpos = d.site_xpos[hub_sites]
        self._hub_xmat = d.site_xmat[hub_sites].reshape(4, 3, 3)
        self._chassis = m.body("chassis").id
        self._chassis_xpos = d.xpos[self._chassis]
        self._chassis_xmat = d.xmat[self._chassis].reshape(3, 3)
        self._wheel_xfrc = d.xfrc_applied[_stride([m.body(f"{w}_wheel").id for w in WHEELS])]
        self._chassis_xfrc = d.xfrc_applied[self._chassis]
        self._steer_ctrl = d.ctrl[_stride([m.actuator(f"{w}_steer").id for w in ("fl", "fr")])]
        self._steer_act = d.act[_stride([int(m.actuator(f"{w}_steer").actadr[0])
                                         for w in ("fl", "fr")])]
        torque = _stride([m.actuator(f"{w}_torque").id for w in WHEELS])
        self._torque_ctrl = d.ctrl[torque]
        self._torque_out = d.actuator_force[torque]

        self._surface_mu = world.surface_mu()
        # Per wheel: carcass deflections u, v (m); Fz (N) and mu of the last
        # contact solve; the tyre forces and hub velocities of the last step;
        # how many steps the wheel has had no road contact.
        self.tyre_state = np.zeros((8, 4))
        self.airborne_steps = np.zeros(4)

    # --- set-up -------------------------------------------------------------
    def reset(self, speed_mps: float = 0.0, x_m: float = 0.0, y_m: float = 0.0,
              yaw_rad: float = 0.0) -> None:
        """Put the car at rest on its suspension at a pose, rolling at a speed."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.qpos[0:2] = x_m, y_m
        d.qpos[3:7] = np.cos(yaw_rad / 2), 0, 0, np.sin(yaw_rad / 2)
        d.qvel[0:2] = speed_mps * np.cos(yaw_rad), speed_mps * np.sin(yaw_rad)
        for w in WHEELS:
            d.joint(f"{w}_spin").qvel[0] = speed_mps / self.radius_m
        self.tyre_state[:] = 0.0
        self.airborne_steps[:] = 0
        mujoco.mj_forward(m, d)
        _read_contacts(self._contact, self._surface_mu, self.tyre_state, self.airborne_steps)
        # One step with no commands makes every derived array describe t = 0.
        self.command(np.zeros(2), np.zeros(4), 1.0)
        self.step(1)

    # --- commands -------------------------------------------------------------
    def command(self, steer_rad: np.ndarray, torque_nm: np.ndarray, hold_s: float) -> None:
        """Steer the front wheels toward angles (fl, fr) over hold_s, and set torques.

        The rack actuator integrates a rate; the rate is chosen to reach the
        target in hold_s and MuJoCo clips it to the rack's rate limit (and
        the angle to its range).
        """
        self._steer_ctrl[:] = (np.asarray(steer_rad) - self._steer_act) / hold_s
        self._torque_ctrl[:] = torque_nm
        # Aerodynamic drag on the chassis, held over the control tick.
        v = self.data.qvel[0:2]
        drag = -0.5 * self.params.air_density_kgpm3 * self.params.drag_area_m2 * np.hypot(*v) * v
        self._chassis_xfrc[0:2] = drag

    # --- the physics step ------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance n physics steps with the tyre forces applied (compiled loop)."""
        _physics_steps(self.model._address, self.data._address, n, self.timestep_s,
                       self.radius_m, self.params.tyre, self.params.static_load_n,
                       self._surface_mu, self._hub_vel, self._hub_xmat, self._spin,
                       self._contact, self._wheel_xfrc, self.tyre_state, self.airborne_steps)

    @property
    def fz_n(self) -> np.ndarray:
        return self.tyre_state[2]

    @property
    def mu(self) -> np.ndarray:
        return self.tyre_state[3]

    @property
    def fx_n(self) -> np.ndarray:
        return self.tyre_state[4]

    @property
    def fy_n(self) -> np.ndarray:
        return self.tyre_state[5]

    @property
    def vx_wheel_mps(self) -> np.ndarray:
        return self.tyre_state[6]

    @property
    def vy_wheel_mps(self) -> np.ndarray:
        return self.tyre_state[7]

    # --- named state (the snapshot described in the module doc) ---------------
    @property
    def snapshot_time_s(self) -> float:
        return float(self.data.time - self.timestep_s)

    def position_m(self) -> np.ndarray:
        return self._chassis_xpos

    def rotation(self) -> np.ndarray:
        """Chassis rotation matrix, body to world."""
        return self._chassis_xmat

    def yaw_rad(self) -> float:
        r = self._chassis_xmat
        return float(np.arctan2(r[1, 0], r[0, 0]))

    def cm_velocity_body(self) -> np.ndarray:
        """Velocimeter at the chassis centre of mass, body frame, m/s."""
        return self._cm_vel

    def accelerometer(self) -> np.ndarray:
        """Specific force at the IMU (a - g), body frame, m/s^2."""
        return self._acc

    def gyro(self) -> np.ndarray:
        """Angular velocity at the IMU, body frame, rad/s."""
        return self._gyro

    def wheel_spin_radps(self) -> np.ndarray:
        return self._spin

    def steer_angles_rad(self) -> np.ndarray:
        """Road-wheel angles (fl, fr), rad."""
        return self._steer

    def wheel_torque_nm(self) -> np.ndarray:
        return self._torque_out

    def wheel_centre_z_m(self) -> np.ndarray:
        return self._hub_xpos[:, 2]

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far (name -> count), only those > 0."""
        return {mujoco.mjtWarning(i).name: int(w.number)
                for i, w in enumerate(self.data.warning) if w.number > 0}


@njit
def _read_contacts(contact, surface_mu, state, airborne_steps):
    load = np.maximum(-contact[:, :, 3], 0.0)  # (4, K) normal force per surface
    fz = load.sum(axis=1)
    in_contact = fz > 0
    state[2] = fz
    state[3] = np.where(in_contact, (load @ surface_mu) / np.where(in_contact, fz, 1.0), 0.0)
    airborne_steps[:] = np.where(in_contact, 0.0, airborne_steps + 1.0)


@njit
def _physics_steps(model_ptr, data_ptr, n, dt, radius, tyre: TyreParams, fz0, surface_mu,
                   hub_vel, hub_xmat, spin, contact, wheel_xfrc, state, airborne_steps):
    for _ in range(n):
        mj_step1(model_ptr, data_ptr)
        # Hub velocity and heading in the road plane (z up).
        v_world_x = np.sum(hub_xmat[:, 0, :] * hub_vel, axis=1)
        v_world_y = np.sum(hub_xmat[:, 1, :] * hub_vel, axis=1)
        norm = np.hypot(hub_xmat[:, 0, 0], hub_xmat[:, 1, 0])
        cos = hub_xmat[:, 0, 0] / norm
        sin = hub_xmat[:, 1, 0] / norm
        vx = v_world_x * cos + v_world_y * sin
        vy = v_world_y * cos - v_world_x * sin
        u, v, fx, fy = transient_step(state[0], state[1], vx, vy, spin, state[2], state[3], fz0,
                                      radius, tyre, dt)
        fx_world = fx * cos - fy * sin
        fy_world = fx * sin + fy * cos
        # Force at the contact point, R below the hub: torque (0, 0, -R) x F,
        # plus the rolling-resistance moment about the world axle.
        moment = rolling_resistance_moment(spin, state[2], radius, tyre.rolling_resistance)
        wheel_xfrc[:, 0] = fx_world
        wheel_xfrc[:, 1] = fy_world
        wheel_xfrc[:, 2] = 0.0
        wheel_xfrc[:, 3] = radius * fy_world + moment * hub_xmat[:, 0, 1]
        wheel_xfrc[:, 4] = -radius * fx_world + moment * hub_xmat[:, 1, 1]
        wheel_xfrc[:, 5] = moment * hub_xmat[:, 2, 1]
        state[0] = u
        state[1] = v
        state[4] = fx
        state[5] = fy
        state[6] = vx
        state[7] = vy
        mj_step2(model_ptr, data_ptr)
        _read_contacts(contact, surface_mu, state, airborne_steps)
