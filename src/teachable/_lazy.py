"""Names of a package imported when first used (PEP 562 module ``__getattr__``), so that
importing the package costs nothing the caller does not ask for."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_attributes(package: str, where: dict[str, str], namespace: dict
                    ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """A package's ``__getattr__`` and ``__dir__`` for the names in ``where``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    where : dict
        Public name -> the submodule (relative to ``package``, e.g. ``"gp.kernels"``) that
        defines it.
    namespace : dict
        The package's ``globals()``: a name, once imported, is kept there, so that later
        accesses skip the hook.
    """
    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{where[name]}", package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__
