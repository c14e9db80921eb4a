"""Traced programs kept across processes: `cached_jit`, and the counters a benchmark prints.

JAX's persistent compile cache (`lowthrust._jax`) skips XLA's compilation in a new process, but
not the tracing and lowering that come before it: every process traces each function again to
find out what to look up. For the direct method's flight and sensitivities that tracing is most
of the start-up of a small problem (power T = 1.741, warm compile cache: 2.4 s of tracing and 0.3
s of lowering against 0.6 s of loading the compiled code; ``benchmarks/small_problems.py``).

`cached_jit(fn, name, key)` is ``jax.jit(fn)`` whose lowered program is kept on disk with
``jax.export`` (StableHLO, serialised), under a name made of ``key`` (what the function depends on:
`lowthrust.flight.structure_key`), the argument shapes and dtypes, the JAX version and a hash of
lowthrust's own source files (any change of the code makes new entries). A later process, or a
second problem of the same structure, deserialises it instead of tracing, and XLA's compile cache
then supplies the executable: nothing is traced or compiled again.

Where serialisation is not available (``flatbuffers`` absent, ``LOWTHRUST_CACHE=`` empty, a
read-only cache) the function is plain ``jax.jit``; the results are the same either way.

`counts()` returns what happened in this process: functions exported (traced) and loaded, and
from JAX's own monitoring events XLA compilations, persistent-cache hits and misses and traces.
"""

from __future__ import annotations

import collections
import hashlib
import os
from pathlib import Path

import jax

_COUNTS: collections.Counter = collections.Counter()
_SOURCE_HASH: list[str] = []
_EVENTS = {
    "/jax/core/compile/backend_compile_duration": "xla_compilations",
    "/jax/core/compile/jaxpr_trace_duration": "jax_traces",
    "/jax/compilation_cache/cache_hits": "persistent_cache_hits",
    "/jax/compilation_cache/cache_misses": "persistent_cache_misses",
}


def _on_event(event, *args, **kwargs):
    name = _EVENTS.get(event)
    if name is not None:
        _COUNTS[name] += 1


jax.monitoring.register_event_listener(_on_event)
jax.monitoring.register_event_duration_secs_listener(_on_event)


def counts() -> dict:
    """Counters of this process (see the module docstring); a snapshot."""
    return dict(_COUNTS)


def _directory() -> Path | None:
    setting = jax.config.jax_compilation_cache_dir
    if not setting or os.environ.get("LOWTHRUST_TRACE_CACHE", "1") == "0":
        return None
    return Path(setting) / "lowthrust-exported"


def _source_hash() -> str:
    """SHA-256 of lowthrust's source files (paths and contents), once per process."""
    if not _SOURCE_HASH:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
        h.update(jax.__version__.encode())
        _SOURCE_HASH.append(h.hexdigest())
    return _SOURCE_HASH[0]


def _serialization_available() -> bool:
    try:
        import flatbuffers  # noqa: F401
    except ImportError:
        return False
    return True


class cached_jit:  # noqa: N801  (used like jax.jit)
    """``jax.jit(fn)`` whose lowered program is kept on disk (module docstring). ``key``: a
    deterministic description of everything ``fn`` closes over (its ``repr`` is hashed)."""

    def __init__(self, fn, name: str, key):
        self.jitted = jax.jit(fn)
        self.name = name
        self.key = repr(key)
        self._calls: dict = {}

    def lower(self, *args):
        return self.jitted.lower(*args)

    def __call__(self, *args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        if any(isinstance(a, jax.core.Tracer) for a in leaves):
            return self.jitted(*args)  # called inside a transformation (grad, vmap, jit): the traced function
        # the in-memory key: cheap to build (called every iteration); the on-disk name spells it out
        key = (tree, tuple(_leaf_key(a) for a in leaves), bool(jax.config.jax_enable_x64))
        f = self._calls.get(key)
        if f is None:
            sig = (str(tree), tuple((tuple(jnp_shape(a)), str(jnp_dtype(a)), bool(getattr(a, "weak_type", False)))
                                    for a in leaves), bool(jax.config.jax_enable_x64))
            f = self._calls[key] = self._load_or_export(args, sig)
        return f(*args)

    def _load_or_export(self, args, sig):
        directory = _directory()
        if directory is None or not _serialization_available():
            _COUNTS["plain_jit"] += 1
            return self.jitted
        digest = hashlib.sha256(repr((_source_hash(), self.name, self.key, sig)).encode()).hexdigest()[:32]
        path = directory / f"{self.name}-{digest}.bin"
        if path.is_file():
            try:
                exported = jax.export.deserialize(bytearray(path.read_bytes()))
                _COUNTS["exported_loaded"] += 1
                return jax.jit(exported.call)
            except Exception:  # a damaged or foreign entry: trace again and replace it
                pass
        try:
            exported = jax.export.export(self.jitted)(*args)
            blob = exported.serialize()
        except Exception:  # a function export cannot express: plain jit
            _COUNTS["plain_jit"] += 1
            return self.jitted
        _COUNTS["exported_traced"] += 1
        try:
            directory.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(blob)
            tmp.replace(path)  # atomic: a concurrent process reads the old file or the new one
        except OSError:
            pass
        return jax.jit(exported.call)


def _leaf_key(a):
    dtype = getattr(a, "dtype", None)
    if dtype is None:
        return type(a)  # a Python scalar: its dtype follows from its type and the x64 flag
    return a.shape, dtype, bool(getattr(a, "weak_type", False))


def jnp_shape(a):
    return getattr(a, "shape", ())


def jnp_dtype(a):
    dtype = getattr(a, "dtype", None)
    if dtype is not None:
        return dtype
    return jax.numpy.asarray(a).dtype
