"""The registry of the flight-code generator's back-ends: the one place that knows which there are.

Built-in back-ends are the modules of this package (each names its :class:`~.base.Backend` ``BACKEND``),
found with pkgutil; a back-end of another package is declared in the entry-point group ``crmgen.backends``
(``name = "package.module:BACKEND"``) or registered at run time with :func:`register`. Adding one is writing
one module (with its templates and runtime part beside it); nothing else names back-ends. The order is the
back-ends' ``order`` (then name): the first is the default.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator, Mapping

from ...errors import CrmgenError
from .base import Backend, Printer

ENTRY_POINT_GROUP = "crmgen.backends"

__all__ = ["Backend", "Printer", "ENTRY_POINT_GROUP", "register", "unregister", "get", "names", "all_backends",
           "default", "view"]

_registry: dict[str, Backend] = {}
_found = False


def _add(backend: Backend, replace: bool = False) -> Backend:
    if not isinstance(backend, Backend) or not backend.name:
        raise CrmgenError(f"back-end {backend!r}: not a named generator.codegen.backends.Backend")
    if backend.name in _registry and not replace and _registry[backend.name] is not backend:
        raise CrmgenError(f"back-end {backend.name!r}: registered twice")
    _registry[backend.name] = backend
    return backend


def _find() -> None:
    global _found
    if _found:
        return
    _found = True
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        if isinstance(getattr(module, "BACKEND", None), Backend):
            _add(module.BACKEND)
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        _add(ep.load())


def register(backend: Backend, replace: bool = False) -> Backend:
    """Add a back-end (returned); a second one of the same name is refused unless ``replace``."""
    _find()
    return _add(backend, replace)


def unregister(name: str) -> None:
    """Remove a registered back-end (a test's, when it is done)."""
    _find()
    _registry.pop(name, None)


def all_backends() -> list[Backend]:
    _find()
    return sorted(_registry.values(), key=lambda b: (b.order, b.name))


def names() -> tuple[str, ...]:
    return tuple(b.name for b in all_backends())


def default() -> Backend:
    return all_backends()[0]


def get(name: str) -> Backend:
    """The back-end of that name; CrmgenError naming the known ones otherwise."""
    _find()
    if name not in _registry:
        raise CrmgenError(f"--numeric: expected one of {', '.join(names())}, got {name!r}")
    return _registry[name]


class _View(Mapping):
    """{name: attribute of the back-end} over the registered back-ends, as they are when read."""

    def __init__(self, attr: str):
        self._attr = attr

    def __getitem__(self, name: str):
        _find()
        return getattr(_registry[name], self._attr)

    def __iter__(self) -> Iterator[str]:
        return iter(names())

    def __len__(self) -> int:
        return len(names())


def view(attr: str) -> Mapping:
    """A read-only mapping of every registered back-end's name to one of its attributes."""
    return _View(attr)
