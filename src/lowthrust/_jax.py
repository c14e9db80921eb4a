"""JAX set-up shared by the whole package: float64 everywhere and a persistent compile cache.

Imported first by ``lowthrust/__init__.py`` so that no array is ever created in float32.
The cache lives in ``$LOWTHRUST_CACHE`` (default ``~/.cache/lowthrust/jax``); repeated runs of the
same problem then skip XLA compilation.
"""

from __future__ import annotations

import os
from pathlib import Path

# XLA's CPU runtime runs every kernel of a while-loop body through its thunk executor, which for
# bodies of more than a few dozen small kernels (an extremal flow in the DOP853 stage loop: ~36)
# takes a slow concurrent path: ~4.5 us per stage. Loops whose body accesses fewer bytes than this
# threshold are compiled as one function instead (XLA's small-while-loop hoisting; default threshold
# far lower): the 3 N GEO shot at 1e-12 takes 6.4 ms instead of 41 ms, same result to 4e-15
# (`benchmarks/indirect_speed.py --loop-baseline`). 1e5 bytes is the smallest power of ten that
# takes in the shot's loops with up to 4 tangents (`jacfwd_chunked`); 1e6 also takes in the MLM's
# big reverse-mode scans, whose compile time then doubles (cold cache: 132 s instead of 67 s for
# tests/test_mlm.py::test_transition_matrix_jacobian_equals_reverse_mode[geo_3N_14deg]; 65 s at 1e5).
# It must be set before JAX creates its CPU backend; a user's own --xla_backend_extra_options is
# left alone. LOWTHRUST_SMALL_LOOP_BYTES=0 switches it off.
try:
    SMALL_LOOP_BYTES = int(os.environ.get("LOWTHRUST_SMALL_LOOP_BYTES", "100000"))
except ValueError:  # bad input: one line, exit status 2, as for a problem file
    import sys

    print("lowthrust: LOWTHRUST_SMALL_LOOP_BYTES: expected an integer number of bytes (0: off), got "
          f"{os.environ['LOWTHRUST_SMALL_LOOP_BYTES']!r}", file=sys.stderr)
    raise SystemExit(2) from None
XLA_FLAGS_GIVEN = os.environ.get("XLA_FLAGS", "")  # as the process had them (a subprocess baseline uses it)
if SMALL_LOOP_BYTES > 0 and "xla_backend_extra_options" not in XLA_FLAGS_GIVEN:
    os.environ["XLA_FLAGS"] = (XLA_FLAGS_GIVEN + " --xla_backend_extra_options="
                               f"xla_cpu_small_while_loop_byte_threshold={SMALL_LOOP_BYTES}").strip()

import jax  # noqa: E402  (after XLA_FLAGS)
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_platforms", os.environ.get("JAX_PLATFORMS", "cpu"))

_cache = Path(os.environ.get("LOWTHRUST_CACHE", Path.home() / ".cache" / "lowthrust" / "jax"))
try:
    _cache.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(_cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
except OSError:  # a read-only home: run without the cache rather than fail
    pass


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
