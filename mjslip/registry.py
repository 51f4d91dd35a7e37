"""Registries: the named doors through which estimators, controllers and tyre models come in.

A registry maps a name to an entry (a class or a record) and is filled by the
modules of one package: each module registers what it defines when it is
imported, and the registry imports every module of its package the first
time it is asked (modules only: a subpackage holds shared machinery, imported
by the modules that need it), so a new entry is one new file. The CLI, ``mjslip.env``,
the summaries and the sweeps all ask the same registry; an unknown name is
one ``UserError`` naming the allowed names and the nearest match.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Generic, Iterator, TypeVar

from mjslip.errors import UserError, did_you_mean

T = TypeVar("T")


class Registry(Generic[T]):
    """Name -> entry, discovered from the modules of ``package``."""

    def __init__(self, kind: str, package: str):
        """kind: what the entries are, for messages (e.g. "estimator"); package: dotted name."""
        self.kind = kind
        self.package = package
        self._entries: dict[str, T] = {}
        self._discovered = False

    def register(self, name: str, entry: T) -> T:
        if name in self._entries and self._entries[name] is not entry:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[name] = entry
        return entry

    def _discover(self) -> None:
        if self._discovered:
            return
        self._discovered = True
        package = importlib.import_module(self.package)
        for module in pkgutil.iter_modules(getattr(package, "__path__", [])):  # a module: itself
            if not module.name.startswith("_") and not module.ispkg:
                importlib.import_module(f"{self.package}.{module.name}")

    def names(self) -> list[str]:
        self._discover()
        return sorted(self._entries)

    def items(self) -> Iterator[tuple[str, T]]:
        self._discover()
        return iter(sorted(self._entries.items()))

    def get(self, name: str, flag: str | None = None) -> T:
        """The entry called ``name``; otherwise a UserError naming the allowed names."""
        self._discover()
        if name in self._entries:
            return self._entries[name]
        flag = flag or f"--{self.kind}"
        raise UserError(f"{flag} {name!r}: unknown {self.kind}"
                        f"{did_you_mean(name, self._entries)}; allowed: "
                        f"{', '.join(self.names())}")
