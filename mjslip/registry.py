"""Registries: the named doors through which estimators, controllers and tyre models come in.

A registry maps a name to an entry (a class or a record) and is filled by the
modules of one package: each module registers what it defines when it is
imported, and the registry imports every module of its package the first
time it is asked (modules only: a subpackage holds shared machinery, imported
by the modules that need it), so a new entry is one new file. The CLI, ``mjslip.env``,
the summaries and the sweeps all ask the same registry; an unknown name is
one ``UserError`` naming the allowed names and the nearest match.

Asked for one name, a registry first reads its package's sources (without importing them)
for the classes they register under a literal ``name = "..."``: a declared name imports
only its own module, and a name no module declares is refused without importing any (the
estimators and controllers import numba, half a second). A module that registers something
the reading cannot name (a record, a computed name) makes the registry import every module
before it refuses a name.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
from pathlib import Path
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
        self._declarations: tuple[dict[str, str], bool] | None = None

    def register(self, name: str, entry: T) -> T:
        if name in self._entries and self._entries[name] is not entry:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[name] = entry
        return entry

    def _modules(self) -> list[str]:
        package = importlib.import_module(self.package)
        return [m.name for m in pkgutil.iter_modules(getattr(package, "__path__", []))
                if not m.name.startswith("_") and not m.ispkg]  # a module: itself

    def _discover(self) -> None:
        if self._discovered:
            return
        self._discovered = True
        for name in self._modules():
            importlib.import_module(f"{self.package}.{name}")

    def _declared(self) -> tuple[dict[str, str], bool]:
        """(name -> module of each class registered with a literal name, whether every
        module that registers something was read so), from the sources (module doc)."""
        if self._declarations is None:
            folder = Path(importlib.import_module(self.package).__file__).parent
            names, complete = {}, True
            for module in self._modules():
                try:
                    source = (folder / f"{module}.py").read_text()
                    found = _registered_names(source)
                except (OSError, SyntaxError, ValueError):
                    found = None
                if found is None or (not found and "register" in source):
                    complete = False
                names.update((n, f"{self.package}.{module}") for n in found or ())
            self._declarations = (names, complete)
        return self._declarations

    def names(self) -> list[str]:
        self._discover()
        return sorted(self._entries)

    def items(self) -> Iterator[tuple[str, T]]:
        self._discover()
        return iter(sorted(self._entries.items()))

    def get(self, name: str, flag: str | None = None) -> T:
        """The entry called ``name``; otherwise a UserError naming the allowed names."""
        if name not in self._entries and not self._discovered:
            declared, complete = self._declared()
            if name in declared:
                importlib.import_module(declared[name])
            if name not in self._entries and not complete:
                self._discover()
            allowed = sorted(set(declared) | set(self._entries))
        else:
            allowed = self.names()
        if name in self._entries:
            return self._entries[name]
        flag = flag or f"--{self.kind}"
        raise UserError(f"{flag} {name!r}: unknown {self.kind}"
                        f"{did_you_mean(name, allowed)}; allowed: {', '.join(allowed)}")


def _registered_names(source: str) -> list[str] | None:
    """The literal ``name`` of each top-level class decorated with ``register`` in a module's
    source; None if one has no literal name, or ``register`` is also called (a record, or a
    name computed at import)."""
    if "register(" in source.replace("def register(", ""):
        return None
    names = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.ClassDef) and any(map(_is_register, node.decorator_list)):
            literal = next((s.value.value for s in node.body
                            if isinstance(s, ast.Assign) and len(s.targets) == 1
                            and isinstance(s.targets[0], ast.Name) and s.targets[0].id == "name"
                            and isinstance(s.value, ast.Constant)
                            and isinstance(s.value.value, str)), None)
            if literal is None:
                return None
            names.append(literal)
    return names


def _is_register(node: ast.AST) -> bool:
    return ((isinstance(node, ast.Name) and node.id == "register")
            or (isinstance(node, ast.Attribute) and node.attr == "register"))
