"""JAX set-up of the package: float64 where lowthrust computes, a persistent compile cache (the
XLA small-loop flag is set before JAX is imported, `lowthrust._env`). This module is imported where
lowthrust first needs JAX (not by ``import lowthrust`` itself); it changes nothing else in the
process.

- **float64** is needed by every lowthrust computation (the solvers converge to 1e-12). It is
  switched on *inside* lowthrust's entry points only, with JAX's own context manager
  ``jax.enable_x64(True)`` (the `float64` decorator below, on `load_problem`, `solve`,
  `fly_problem`, `verify_solution`, `export_solution`, `sample`, `plot_solution`, ``reproduce`` and
  the CLI): a notebook's own JAX code keeps its default (float32) dtype. Code that calls
  lowthrust's internals directly (below those entry points) wraps them in ``with
  lowthrust.float64():`` or switches float64 on for the whole process with
  ``jax.config.update("jax_enable_x64", True)`` (what the test suite does).
- **The platform** is JAX's choice (``JAX_PLATFORMS``, ``jax.config``): lowthrust does not set it.
- **The small-loop flag**: `lowthrust._env` (`SMALL_LOOP_BYTES`, `SMALL_LOOP_ACTIVE` and
  `SETUP_ERROR` are re-exported here).
- **The compile cache** lives in ``$LOWTHRUST_CACHE`` (default ``~/.cache/lowthrust/jax``;
  ``LOWTHRUST_CACHE=`` empty: none); repeated runs of the same problem then skip XLA
  compilation. It is set only when no cache directory is configured already (the option is
  process-wide in JAX).
"""

from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp

from ._env import SETUP_ERROR, SMALL_LOOP_ACTIVE, SMALL_LOOP_BYTES, XLA_FLAGS_GIVEN  # noqa: F401

_cache_setting = os.environ.get("LOWTHRUST_CACHE", str(Path.home() / ".cache" / "lowthrust" / "jax"))
if _cache_setting and not jax.config.jax_compilation_cache_dir:
    try:
        Path(_cache_setting).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", _cache_setting)
        # every program, however quick to compile: a small problem's first solve makes ~27 programs
        # of 20-100 ms each; with JAX's default threshold (1 s; it was 0.5 s here) 16 of them were
        # compiled again in every process (benchmarks/small_problems.py, first call: power 2.92 ->
        # 2.37 s, sail 3.51 -> 2.24 s)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        # JAX's default also turns on XLA's GPU autotuning cache, inside this directory: its path
        # then goes into every program's compile options, so into every cache key, and a cache
        # copied or mounted elsewhere (a sweep benchmark's copy, a cluster's shared disk at
        # another path, another user's home) never hits: measured, a GEO case from a copied
        # cache compiled every program again (first flight 8.5 - 14 s against 0.6 - 1.0 s). A
        # user's own JAX_PERSISTENT_CACHE_ENABLE_XLA_CACHES is kept; a JAX without the option has
        # no such cache either.
        if "JAX_PERSISTENT_CACHE_ENABLE_XLA_CACHES" not in os.environ:
            try:
                jax.config.update("jax_persistent_cache_enable_xla_caches", None)
            except AttributeError:
                pass
    except OSError:  # a read-only home: run without the cache rather than fail
        pass


_warned = []


def _warn_setup():
    """`SETUP_ERROR` as a warning, once, at the first lowthrust computation (not at import)."""
    if SETUP_ERROR and not _warned:
        _warned.append(True)
        warnings.warn(f"lowthrust: {SETUP_ERROR}; the small-loop setting is left off", stacklevel=3)


def float64(fn=None):
    """float64 for lowthrust's computations, nowhere else.

    ``float64(fn)``, i.e. as a decorator (``@float64``): ``fn`` runs inside
    ``jax.enable_x64(True)``; called with no argument (``with lowthrust.float64():``) it is that
    context manager. JAX's setting is
    thread-local and restored on exit, so the caller's own JAX code is untouched."""
    if fn is None:
        _warn_setup()
        return jax.enable_x64(True)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        _warn_setup()
        with jax.enable_x64(True):
            return fn(*args, **kwargs)

    return wrapper


# tangents per forward-mode pass of a shooting Jacobian (`jacfwd_chunked`)
JACOBIAN_CHUNK = 4


def jacfwd_chunked(fun, chunk=JACOBIAN_CHUNK, has_aux=False):
    """``jax.jacfwd(fun, has_aux=has_aux)`` for a function of one vector, with the tangents pushed
    ``chunk`` at a time (a ``lax.map`` over chunks of the basis; the primal is recomputed per chunk).

    Why: a forward-mode derivative of an adaptive integration carries the tangents through its
    while loops; with more than ~7 tangents at once XLA no longer compiles those loops as single
    functions (see ``SMALL_LOOP_BYTES``) and every step goes through the slow thunk path again.
    Measured on the 3 N GEO Newton iteration (11 tangents, ``benchmarks/indirect_speed.py``): 0.37 s
    all at once, 0.14 s 4 at a time (3 or 6 at a time: 0.136 / 0.131 s; 1 at a time 0.166 s).
    """

    def jac(x, *args):
        x = jnp.asarray(x)
        n = x.shape[0]
        k = min(chunk, n)
        m = -(-n // k)
        basis = jnp.concatenate([jnp.eye(n, dtype=x.dtype), jnp.zeros((m * k - n, n), x.dtype)]).reshape(m, k, n)

        def push(T):
            def one(t):
                if has_aux:
                    y, dy, aux = jax.jvp(lambda v: fun(v, *args), (x,), (t,), has_aux=True)
                    return y, dy, aux
                y, dy = jax.jvp(lambda v: fun(v, *args), (x,), (t,))
                return y, dy, None

            return jax.vmap(one, out_axes=(None, 0, None))(T)

        _, dys, auxs = jax.lax.map(push, basis)
        dy = jax.tree_util.tree_map(lambda d: jnp.moveaxis(d.reshape((m * k,) + d.shape[2:])[:n], 0, -1), dys)
        if has_aux:
            return dy, jax.tree_util.tree_map(lambda a: a[0], auxs)
        return dy

    return jac
