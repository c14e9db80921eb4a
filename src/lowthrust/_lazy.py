"""JAX imported on first use, for the modules a problem file's validation passes through (the
models, the terminal conditions): loading and checking a file then costs no JAX import unless a
check computes with JAX, so a bad file is rejected at once.

- `jnp` is ``jax.numpy`` behind a proxy: the first attribute taken from it imports JAX (through
  `lowthrust._jax`, which sets the compile cache up) and every later one is a plain lookup.
- `float64_when_needed` runs a function without JAX; if the function reaches for JAX (its first
  `jnp` attribute), it is run again from the start inside `lowthrust.float64`, so that whatever
  it computes with JAX is float64, as with the `float64` decorator. Only for functions without side
  effects (the problem-file parser), since they may run twice.
"""

from __future__ import annotations

import functools
import importlib
import sys
import threading

_state = threading.local()


class _NeedJax(BaseException):
    """JAX was reached inside `float64_when_needed` before it was imported (not an error: the
    function is run again in float64; a BaseException so that no ``except Exception`` swallows it)."""


class LazyModule:
    """A module imported at its first attribute access (after `lowthrust._jax`)."""

    def __init__(self, name: str):
        self.__dict__["_name"] = name
        self.__dict__["_module"] = None

    def __getattr__(self, attr):
        module = self.__dict__["_module"]
        if module is None:
            if getattr(_state, "pending", 0) and "jax" not in sys.modules:
                raise _NeedJax
            from . import _jax  # noqa: F401  (the compile cache and the flags before the first computation)

            module = importlib.import_module(self.__dict__["_name"])
            self.__dict__["_module"] = module
        value = getattr(module, attr)
        self.__dict__[attr] = value  # the next lookup of this name does not come here
        return value

    def __repr__(self):
        return f"<lazy module {self.__dict__['_name']!r}>"


jnp = LazyModule("jax.numpy")


def float64_when_needed(fn):
    """Like `lowthrust.float64` for a function without side effects, but importing JAX only if
    the function uses it (module docstring)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if "jax" not in sys.modules:
            _state.pending = getattr(_state, "pending", 0) + 1
            try:
                return fn(*args, **kwargs)
            except _NeedJax:
                if _state.pending > 1:  # an outer call of the same kind runs again from its start
                    raise
            finally:
                _state.pending -= 1
        from ._jax import float64

        return float64(fn)(*args, **kwargs)

    return wrapper
