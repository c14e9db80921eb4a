"""JAX set-up of the package: float64 where lowthrust computes, the XLA small-loop flag, a
persistent compile cache. Importing lowthrust changes nothing else in the process.

- **float64** is needed by every lowthrust computation (the solvers converge to 1e-12). It is
  switched on *inside* lowthrust's entry points only, with JAX's own context manager
  ``jax.enable_x64(True)`` (the `float64` decorator below, on `load_problem`, `solve`,
  `fly_problem`, `verify_solution`, `export_solution`, `sample`, `plot_solution`, ``reproduce`` and
  the CLI): a notebook's own JAX code keeps its default (float32) dtype. Code that calls
  lowthrust's internals directly (below those entry points) wraps them in ``with
  lowthrust.float64():`` or switches float64 on for the whole process with
  ``jax.config.update("jax_enable_x64", True)`` (what the test suite does).
- **The platform** is JAX's choice (``JAX_PLATFORMS``, ``jax.config``): lowthrust does not set it.
- **The small-loop flag** (`SMALL_LOOP_BYTES`, below) is an ``XLA_FLAGS`` option that XLA reads
  once, when JAX creates its CPU backend, so it is added to ``XLA_FLAGS`` at import, and only if
  no backend exists yet and you have not given ``xla_backend_extra_options`` yourself
  (`SMALL_LOOP_ACTIVE` says whether it was). Import lowthrust before your first JAX computation
  to have it; ``LOWTHRUST_SMALL_LOOP_BYTES=0`` leaves ``XLA_FLAGS`` alone. A malformed value is a
  warning here (the flag is left off) and a one-line error, exit status 2, from the CLI
  (`SETUP_ERROR`); importing never exits the process.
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

#: why lowthrust's set-up could not be done as asked ("" when it could): printed by the CLI
SETUP_ERROR = ""

# XLA's CPU runtime runs every kernel of a while-loop body through its thunk executor, which for
# bodies of more than a few dozen small kernels (an extremal flow in the DOP853 stage loop: ~36)
# takes a slow concurrent path: ~4.5 us per stage. Loops whose body accesses fewer bytes than this
# threshold are compiled as one function instead (XLA's small-while-loop hoisting; default threshold
# far lower): the 3 N GEO shot at 1e-12 takes 6.4 ms instead of 41 ms, same result to 4e-15
# (`benchmarks/indirect_speed.py --loop-baseline`). 1e5 bytes is the smallest power of ten that
# takes in the shot's loops with up to 4 tangents (`jacfwd_chunked`); 1e6 also takes in the MLM's
# big reverse-mode scans, whose compile time then doubles (cold cache: 132 s instead of 67 s for
# tests/test_mlm.py::test_transition_matrix_jacobian_equals_reverse_mode[geo_3N_14deg]; 65 s at 1e5).
try:
    SMALL_LOOP_BYTES = int(os.environ.get("LOWTHRUST_SMALL_LOOP_BYTES", "100000"))
except ValueError:  # a warning at the first computation; the CLI makes it one line and exit status 2
    SETUP_ERROR = ("LOWTHRUST_SMALL_LOOP_BYTES: expected an integer number of bytes (0: off), got "
                   f"{os.environ['LOWTHRUST_SMALL_LOOP_BYTES']!r}")
    SMALL_LOOP_BYTES = 0
XLA_FLAGS_GIVEN = os.environ.get("XLA_FLAGS", "")  # as the process had them (a subprocess baseline uses it)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402


def _backends_exist() -> bool:
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except Exception:  # a JAX without that helper: assume the flag can still act
        return False


SMALL_LOOP_ACTIVE = (SMALL_LOOP_BYTES > 0 and "xla_backend_extra_options" not in XLA_FLAGS_GIVEN
                     and not _backends_exist())
if SMALL_LOOP_ACTIVE:
    os.environ["XLA_FLAGS"] = (XLA_FLAGS_GIVEN + " --xla_backend_extra_options="
                               f"xla_cpu_small_while_loop_byte_threshold={SMALL_LOOP_BYTES}").strip()

_cache_setting = os.environ.get("LOWTHRUST_CACHE", str(Path.home() / ".cache" / "lowthrust" / "jax"))
if _cache_setting and not jax.config.jax_compilation_cache_dir:
    try:
        Path(_cache_setting).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", _cache_setting)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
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

    As a decorator (``@float64``) the function runs inside ``jax.enable_x64(True)``; called with
    no argument (``with lowthrust.float64():``) it is that context manager. JAX's setting is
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
