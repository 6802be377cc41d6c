"""A module imported on first use: ``np = lazy_module("numpy", __name__)``.

The light modules the command line needs to build its parser (:mod:`quadsym.params`,
:mod:`quadsym.validation`) use numpy only inside functions; binding ``np`` to a proxy lets
``quadsym --help`` run without importing numpy.  The first attribute read imports the
module and rebinds the owner's global to it, so every later use is a plain module
attribute (no proxy in the hot path).
"""
import importlib
import sys


class _LazyModule:
    __slots__ = ("_name", "_owner", "_alias")

    def __init__(self, name, owner, alias):
        self._name, self._owner, self._alias = name, owner, alias

    def __getattr__(self, attr):
        mod = importlib.import_module(self._name)
        owner = sys.modules.get(self._owner)
        if owner is not None and getattr(owner, self._alias, None) is self:
            setattr(owner, self._alias, mod)
        return getattr(mod, attr)

    def __repr__(self):
        return f"<module {self._name!r}, imported on first use by {self._owner}>"


def lazy_module(name, owner, alias="np"):
    """A stand-in for module ``name`` bound as ``owner.alias``, imported on first attribute use.

    Parameters
    ----------
    name : str
        The module to import (e.g. ``"numpy"``).
    owner : str
        ``__name__`` of the module that binds the stand-in.
    alias : str
        The global name it is bound to in ``owner``.

    Returns
    -------
    object
        The stand-in (module attributes resolve through it until the first use rebinds).
    """
    return _LazyModule(name, owner, alias)


def lazy_exports(package, exports):
    """A package's ``__getattr__`` (PEP 562) that imports each public name from its module on
    first use: ``__getattr__ = lazy_exports(__name__, {"Params": "params"})``.

    Parameters
    ----------
    package : str
        ``__name__`` of the package.
    exports : dict of str to str
        Public name -> the submodule (relative to ``package``) that defines it.

    Returns
    -------
    callable
        ``__getattr__(name)``: the value, bound in the package once loaded; AttributeError
        for a name not in ``exports``.
    """
    def __getattr__(name):
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{exports[name]}", package), name)
        setattr(sys.modules[package], name, value)
        return value
    return __getattr__
