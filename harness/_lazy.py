"""Names of a flat API loaded on first use, so that importing a package stays cheap."""
from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Any


def lazy_getattr(package: str, api: dict[str, str], namespace: dict[str, Any]) -> Callable[[str], Any]:
    """A module __getattr__ for `package` that imports api[name] (a submodule, relative to it) on
    first use of name and keeps the value in the package's namespace."""
    def __getattr__(name: str):
        module = api.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(f".{module}", package), name)
        namespace[name] = value
        return value
    return __getattr__
