"""Where the packaged data (the MJCF car, the scenario files) lives.

In a wheel, ``assets/`` and ``scenarios/`` are installed as ``mjslip/assets``
and ``mjslip/scenarios``. In an editable install setuptools cannot import
data-only sub-packages mapped with ``package-dir``, so they are found beside
the package in the source tree.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The directory of packaged data ``name`` ("assets" or "scenarios")."""
    for candidate in (_PACKAGE_DIR / name, _PACKAGE_DIR.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"mjslip data directory {name!r} not found beside {_PACKAGE_DIR}")


def car_xml() -> Path:
    """The reference car, ``assets/car.xml``."""
    return data_dir("assets") / "car.xml"
