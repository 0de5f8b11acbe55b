"""Lazy package exports: a name resolves to its module's attribute on first access.

A package ``__init__`` lists ``{name: module}`` and assigns the two functions returned here to
``__getattr__`` and ``__dir__``; it imports the same names under ``if TYPE_CHECKING:`` so type
checkers and IDEs see their real types. Heavy dependencies (TensorFlow, torch, robosuite) thus load
only when a name that needs them is used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` resolving ``exports`` (name -> module) lazily."""
    table = dict(exports)

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        import sys

        return sorted({*vars(sys.modules[package]), *table})

    return __getattr__, __dir__


__all__ = ["lazy_exports"]
