"""What lowthrust sets up in the process before JAX is imported: the XLA small-loop flag (an
environment variable that XLA reads once, when JAX creates its CPU backend). Nothing here imports
JAX or NumPy, so that ``import lowthrust`` and the command line's ``--help`` stay light; the rest of
the JAX set-up (the compile cache, float64) is `lowthrust._jax`, imported where lowthrust first
needs JAX.

- **The small-loop flag** (`SMALL_LOOP_BYTES`, below) is added to ``XLA_FLAGS`` at import, and only
  if no JAX backend exists yet and you have not given ``xla_backend_extra_options`` yourself
  (`SMALL_LOOP_ACTIVE` says whether it was). Import lowthrust before your first JAX computation
  to have it; ``LOWTHRUST_SMALL_LOOP_BYTES=0`` leaves ``XLA_FLAGS`` alone. A malformed value is a
  warning at the first computation (the flag is left off) and a one-line error, exit status 2,
  from the CLI (`SETUP_ERROR`); importing never exits the process.
"""

from __future__ import annotations

import os
import sys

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


def _backends_exist() -> bool:
    if "jax" not in sys.modules:  # no JAX yet: no backend either
        return False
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
