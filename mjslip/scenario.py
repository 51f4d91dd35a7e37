"""Scenarios: one TOML file each, validated on load into typed objects.

A scenario is a registered name (a file in ``scenarios/``) or the path of a
TOML file. ``--speed``, ``--mu`` and ``--set key=value`` (dotted keys, e.g.
``steer.kind=step``, ``car.mass_kg=1500``) override any field. Every error
names the file, the key, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from mjslip.controllers.open_loop import SteerProgramme
from mjslip.errors import UserError
from mjslip.params import CAR_OVERRIDES, check_range
from mjslip.resources import data_dir
from mjslip import world as world_mod

STEER_KINDS = ("none", "constant", "step", "sine", "ramp")
FRICTION_KINDS = ("uniform", "split", "step")


@dataclasses.dataclass(frozen=True)
class Road:
    friction: str = "uniform"
    """uniform | split (left mu, right mu_other) | step (mu, then mu_other beyond step_x_m)."""
    mu: float = 1.0
    mu_other: float = 0.3
    step_x_m: float = 100.0
    length_m: float = 0.0
    """Road length ahead of the start, m; 0 = speed x duration + 200 m."""
    width_m: float = 400.0


@dataclasses.dataclass(frozen=True)
class SimSettings:
    physics_rate_hz: float = 500.0
    """MuJoCo step rate, Hz (the tyre model runs every step)."""
    control_rate_hz: float = 100.0
    """Sensor, estimator, controller and log rate, Hz; divides the physics rate."""
    noise: str = "default"
    """Sensor noise model: default | none."""


@dataclasses.dataclass(frozen=True)
class Scenario:
    name: str = ""
    description: str = ""
    duration_s: float = 10.0
    speed_kmh: float = 80.0
    road: Road = Road()
    steer: SteerProgramme = SteerProgramme()
    sim: SimSettings = SimSettings()
    car: dict = dataclasses.field(default_factory=dict)
    source: str = ""

    @property
    def speed_mps(self) -> float:
        return self.speed_kmh / 3.6

    def surfaces(self) -> list[world_mod.Surface]:
        r = self.road
        length = r.length_m or self.speed_mps * self.duration_s + 200.0
        half = r.width_m / 2
        if r.friction == "uniform":
            return world_mod.uniform(r.mu, -30.0, length, half)
        if r.friction == "split":
            return world_mod.split_mu(r.mu, r.mu_other, -30.0, length, half)
        return world_mod.mu_step(r.mu, r.mu_other, r.step_x_m, -30.0, length, half)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


_RANGES = {
    "duration_s": (0.0, 3600.0), "speed_kmh": (0.0, 300.0, False),
    "road.mu": (0.0, 2.0), "road.mu_other": (0.0, 2.0), "road.length_m": (0.0, 1e5, False),
    "road.width_m": (1.0, 1e4), "road.step_x_m": (-1e5, 1e5),
    "steer.amplitude_rad": (-1.2, 1.2, False), "steer.start_s": (0.0, 3600.0, False),
    "steer.frequency_hz": (0.0, 20.0),
    "sim.physics_rate_hz": (50.0, 20000.0, False), "sim.control_rate_hz": (1.0, 20000.0, False),
}
_CHOICES = {"road.friction": FRICTION_KINDS, "steer.kind": STEER_KINDS,
            "sim.noise": ("default", "none")}


def _build(cls, table: dict, prefix: str, where: str):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if key not in fields or key == "source":
            raise UserError(f"{where}: unknown key {dotted!r}; allowed: "
                            f"{', '.join(prefix + k for k in fields if k != 'source')}")
        default = fields[key].default
        if dataclasses.is_dataclass(default):
            if not isinstance(value, dict):
                raise UserError(f"{where}: {dotted} must be a table, got {value!r}")
            values[key] = _build(type(default), value, dotted + ".", where)
        elif key == "car":
            if not isinstance(value, dict):
                raise UserError(f"{where}: car must be a table, got {value!r}")
            for car_key, car_value in value.items():
                if car_key not in CAR_OVERRIDES:
                    raise UserError(f"{where}: unknown car parameter 'car.{car_key}'; allowed: "
                                    + ", ".join(f"car.{k}" for k in sorted(CAR_OVERRIDES)))
                o = CAR_OVERRIDES[car_key]
                check_range(f"car.{car_key}", car_value, o.low, o.high, o.low_open, where)
            values[key] = dict(value)
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise UserError(f"{where}: {dotted}={value!r} must be a string")
            if dotted in _CHOICES and value not in _CHOICES[dotted]:
                raise UserError(f"{where}: {dotted}={value!r}; allowed: "
                                f"{', '.join(_CHOICES[dotted])}")
            values[key] = value
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise UserError(f"{where}: {dotted}={value!r} must be a number")
            if dotted in _RANGES:
                check_range(dotted, value, *_RANGES[dotted], where=where)
            values[key] = float(value)
    return cls(**values)


def registered() -> dict[str, Path]:
    """Scenario name -> file, for every TOML file in ``scenarios/``."""
    return {p.stem: p for p in sorted(data_dir("scenarios").glob("*.toml"))}


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word is a string


def _set_dotted(table: dict, dotted: str, value: Any) -> None:
    *parents, leaf = dotted.split(".")
    for part in parents:
        child = table.setdefault(part, {})
        if not isinstance(child, dict):
            raise UserError(f"--set {dotted}: {part!r} is not a table")
        table = child
    table[leaf] = value


def load(name_or_path: str, speed_kmh: float | None = None, mu: float | None = None,
         sets: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load, override and validate a scenario."""
    path = Path(name_or_path)
    if not (path.suffix == ".toml" and path.exists()):
        known = registered()
        if name_or_path not in known:
            raise UserError(f"scenario {name_or_path!r}: no such scenario or TOML file; "
                            f"registered: {', '.join(known)}")
        path = known[name_or_path]
    try:
        table = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not valid TOML: {exc}") from None
    table.setdefault("name", path.stem)
    if speed_kmh is not None:
        table["speed_kmh"] = speed_kmh
    if mu is not None:
        table.setdefault("road", {})["mu"] = mu
    for item in sets:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise UserError(f"--set {item!r}: expected KEY=VALUE")
        _set_dotted(table, key.strip(), _parse_value(text.strip()))
    scenario = _build(Scenario, table, "", str(path))
    _check_rates(scenario.sim, str(path))
    return dataclasses.replace(scenario, source=str(path))


def _check_rates(sim: SimSettings, where: str) -> None:
    ratio = sim.physics_rate_hz / sim.control_rate_hz
    if ratio < 1:
        raise UserError(f"{where}: sim.control_rate_hz={sim.control_rate_hz:g} is above "
                        f"sim.physics_rate_hz={sim.physics_rate_hz:g}; allowed: at most the "
                        "physics rate")
    if abs(ratio - round(ratio)) > 1e-9:
        raise UserError(f"{where}: sim.control_rate_hz={sim.control_rate_hz:g} must divide "
                        f"sim.physics_rate_hz={sim.physics_rate_hz:g} (a whole number of "
                        "physics steps per control tick)")
