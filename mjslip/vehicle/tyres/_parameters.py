"""The tyre models' parameters: names, meanings and allowed ranges, apart from their compiled
code, so that checking a car's keys (``mjslip.vehicle.params.car_overrides``) imports no
numba. Each model's module registers its table (``tyres.TyreModel.parameters``)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Parameter:
    """What a tyre parameter is and which values it may take (inclusive range)."""

    doc: str
    low: float
    high: float
    low_open: bool = True


P = Parameter

TRANSIENT = {
    "relaxation_length_longitudinal_m": P("sigma_x (sigma_kappa), m", 0.01, 2.0,
                                          low_open=False),
    "relaxation_length_lateral_m": P("sigma_y (sigma_alpha), m", 0.01, 3.0, low_open=False),
    "low_speed_damping_n_s_per_m": P("carcass damping at standstill, N s/m", 0, 1e6,
                                     low_open=False),
    "low_speed_blend_mps": P("speed by which the low-speed damping has faded out, m/s", 0.1,
                             20),
    "rolling_resistance": P("rolling-resistance coefficient", 0, 0.1, low_open=False),
}
"""The parameters of the bounded carcass transients (``transient``), in every model."""

NORMALISED_MF = {
    "longitudinal_stiffness_n": P("C_kappa per tyre at its static load, N", 0, 1e7),
    "cornering_stiffness_n_per_rad": P("C_alpha per tyre at its static load, N/rad", 0, 1e7),
    "load_sensitivity": P("eps in C(Fz) = C0 (Fz/Fz0)^(1-eps)", 0, 1.0, low_open=False),
    "shape_factor": P("Magic Formula shape factor C", 1.0, 2.0),
    **TRANSIENT,
}
"""``normalised-mf``'s."""

_COEFFICIENT = (-1e3, 1e3)
PAC2002 = {
    **{name: P(f"PAC2002 coefficient {name}", *_COEFFICIENT) for name in (
        "p_ex1", "p_ey1", "p_ky1", "r_bx2", "r_ex1", "r_hx1", "r_by2", "r_by3", "r_ey1",
        "r_hy1")},
    "p_cx1": P("PAC2002 shape factor Cfx", 0.1, 3.0),
    "p_dx1": P("PAC2002 longitudinal friction mu_x at nominal load", 0.1, 3.0),
    "p_kx1": P("PAC2002 slip stiffness Kfx / Fz", 0.1, 200.0),
    "p_cy1": P("PAC2002 shape factor Cfy", 0.1, 3.0),
    "p_dy1": P("PAC2002 lateral friction mu_y", 0.1, 3.0),
    "r_bx1": P("PAC2002 combined Fx slope factor", 0.0, 1e3),
    "r_cx1": P("PAC2002 combined Fx shape factor", 0.1, 3.0),
    "r_by1": P("PAC2002 combined Fy slope factor", 0.0, 1e3),
    "r_cy1": P("PAC2002 combined Fy shape factor", 0.1, 3.0),
    **TRANSIENT,
}
"""``pac2002``'s."""

BY_MODEL = {"normalised-mf": NORMALISED_MF, "pac2002": PAC2002}
"""Each model's table by the model's name."""
