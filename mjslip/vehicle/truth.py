"""Ground-truth formulas (ISO 8855), pure and vectorised.

Slip ratio kappa = (omega R - vx_w) / max(|vx_w|, eps), positive under drive;
slip angle alpha = -atan2(vy_w, |vx_w|); body sideslip beta = atan2(vy, vx)
at the centre of mass, in the horizontal frame that follows the heading.
"""

from __future__ import annotations

import numpy as np

SLIP_RATIO_EPS_MPS = 0.5
"""Floor of |vx| in the slip-ratio denominator, m/s (standstill stays finite)."""
SIDESLIP_MIN_SPEED_MPS = 0.1
"""Below this speed beta is undefined and reported as 0."""


def slip_ratio(omega_radps, radius_m, vx_wheel_mps, eps_mps=SLIP_RATIO_EPS_MPS):
    return (omega_radps * radius_m - vx_wheel_mps) / np.maximum(np.abs(vx_wheel_mps), eps_mps)


def slip_angle_rad(vx_wheel_mps, vy_wheel_mps):
    return -np.arctan2(vy_wheel_mps, np.abs(vx_wheel_mps))


def sideslip_rad(vx_mps, vy_mps):
    moving = np.hypot(vx_mps, vy_mps) > SIDESLIP_MIN_SPEED_MPS
    return np.where(moving, np.arctan2(vy_mps, vx_mps), 0.0)


def horizontal_frame(rotation: np.ndarray, vector_body: np.ndarray) -> np.ndarray:
    """A body-frame vector in the horizontal frame of the heading (x fwd, y left, z up)."""
    # Written out, not ``@``: compiled, that calls BLAS, whose kernels (and last bits)
    # differ between CPUs.
    world = (rotation[:, 0] * vector_body[0] + rotation[:, 1] * vector_body[1]
             + rotation[:, 2] * vector_body[2])
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * world[0] + s * world[1], -s * world[0] + c * world[1], world[2]])
