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
second problem of the same structure, deserialises it instead of tracing.

Beside each lowered program its compiled executable is kept too (``jax.experimental.
serialize_executable``), under the hash of the lowered program and of this host (CPU model and
flags, jaxlib version, ``XLA_FLAGS``, the backend): a later process loads it and calls it as it
is, with no lowering and no look-up in JAX's compile cache (which needs the program lowered to
compute its key). Measured on power T = 1.741 (`lowthrust solve --no-plots`, warm): the ten
programs' first calls 0.68 - 0.82 s through JAX's cache, 0.43 s loaded as executables. The
executable is compiled once for that purpose with JAX's compile cache off: an executable JAX's
cache has handed back cannot be serialised again (its kernels are missing when it is loaded:
"Function ... not found"). An entry that fails on its first call is removed and the program
compiled again; a host of another CPU model never sees another host's entries.

Where serialisation is not available (``flatbuffers`` absent, ``LOWTHRUST_CACHE=`` empty,
``LOWTHRUST_TRACE_CACHE=0``, a read-only cache) the function is plain ``jax.jit``; the results are
the same either way.

`counts()` returns what happened in this process: functions exported (traced) and loaded,
executables compiled and loaded, and from JAX's own monitoring events XLA compilations,
persistent-cache hits and misses and traces.
"""

from __future__ import annotations

import atexit
import collections
import hashlib
import os
from pathlib import Path

import jax

from . import _jax  # noqa: F401  (JAX set up first: the small-loop flag, the cache directory)

_COUNTS: collections.Counter = collections.Counter()
_SOURCE_HASH: list[str] = []
_HOST_KEY: list[str] = []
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
        if f is not None:
            return f(*args)
        sig = (str(tree), tuple((tuple(jnp_shape(a)), str(jnp_dtype(a)), bool(getattr(a, "weak_type", False)))
                                for a in leaves), bool(jax.config.jax_enable_x64))
        f, xpath, program = self._load_or_export(args, sig)
        if xpath is not None:  # an executable from disk: its first call shows whether it runs here
            try:
                out = jax.block_until_ready(f(*args))
                _COUNTS["executables_loaded"] += 1
                _USED.append(xpath.name)
                self._calls[key] = f
                return out
            except Exception:  # noqa: BLE001  (a damaged entry, or one this host cannot run)
                _COUNTS["executables_rejected"] += 1
                _remove(xpath)
                f = _compile_and_keep(program(), args, xpath)
        self._calls[key] = f
        return f(*args)

    def _load_or_export(self, args, sig):
        """(callable, the executable's path if it was loaded from disk else None, a function giving
        the lowered program's jitted call: the fallback should that executable fail)."""
        directory = _directory()
        if directory is None or not _serialization_available():
            _COUNTS["plain_jit"] += 1
            return self.jitted, None, None
        digest = hashlib.sha256(repr((_source_hash(), self.name, self.key, sig)).encode()).hexdigest()[:32]
        path = directory / f"{self.name}-{digest}.bin"
        try:
            blob, exported = path.read_bytes(), None
        except OSError:  # not traced yet under this source (its executable may still stand: below)
            blob, exported = self._export(args, path)
            if blob is None:
                return self.jitted, None, None
        xpath = _executable_path(directory, self.name, blob)
        if xpath.is_file():  # no lowering at all: the program is deserialised only if this fails
            try:
                return _executable(xpath), xpath, \
                    lambda: jax.jit((exported or jax.export.deserialize(bytearray(blob))).call)
            except Exception:  # noqa: BLE001  (damaged: compiled again below and replaced)
                _remove(xpath)
        if exported is None:
            try:
                exported = jax.export.deserialize(bytearray(blob))
                _COUNTS["exported_loaded"] += 1
            except Exception:  # noqa: BLE001  (a damaged or foreign entry: trace again and replace it)
                blob, exported = self._export(args, path)
                if blob is None:
                    return self.jitted, None, None
                xpath = _executable_path(directory, self.name, blob)
        return _compile_and_keep(jax.jit(exported.call), args, xpath), None, None

    def _export(self, args, path: Path):
        """Trace the function for ``args`` and keep the program at ``path``: (its bytes, the
        exported program), or (None, None) for a function export cannot express (plain jit)."""
        try:
            exported = jax.export.export(self.jitted)(*args)
            blob = exported.serialize()
        except Exception:  # noqa: BLE001
            _COUNTS["plain_jit"] += 1
            return None, None
        _COUNTS["exported_traced"] += 1
        _atomic_write(path, blob)
        return blob, exported


def _atomic_write(path: Path, blob: bytes):
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(blob)
        tmp.replace(path)  # atomic: a concurrent process reads the old file or the new one
    except OSError:
        pass


def _remove(path: Path):
    try:
        path.unlink()
    except OSError:
        pass


def _host_key() -> str:
    """What an executable compiled here depends on beyond its program: the CPU (model and flags:
    XLA compiles for the host's instruction set), jaxlib, ``XLA_FLAGS`` and the backend."""
    if not _HOST_KEY:
        import platform

        import jaxlib

        try:
            cpu = sorted({line.strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                          if line.startswith(("model name", "flags"))})
        except OSError:
            cpu = [platform.processor()]
        backend = jax.devices()[0].client
        h = hashlib.sha256(repr((cpu, platform.machine(), jaxlib.__version__, os.environ.get("XLA_FLAGS", ""),
                                 backend.platform, backend.platform_version, len(jax.devices()))).encode())
        _HOST_KEY.append(h.hexdigest()[:16])
    return _HOST_KEY[0]


def _executable_path(directory: Path, name: str, blob: bytes) -> Path:
    """Where the executable of a lowered program (its serialised bytes) compiled on this host is kept:
    named by the program, not by lowthrust's source, so an edit that leaves a program unchanged
    keeps its executable."""
    return directory / f"{name}-{hashlib.sha256(bytes(blob)).hexdigest()[:32]}-{_host_key()}.xla"


def _load_executable(xpath: Path):
    import pickle

    from jax.experimental import serialize_executable

    serialized, in_tree, out_tree = pickle.loads(xpath.read_bytes())
    return serialize_executable.deserialize_and_load(serialized, in_tree, out_tree)


def _executable(xpath: Path):
    """The executable at ``xpath``: the one `prefetch` loaded (waiting for it if it is on its way), or
    loaded now."""
    future = _PREFETCHED.pop(xpath.name, None)
    if future is not None:
        _COUNTS["executables_prefetched"] += 1
        return future.result()
    return _load_executable(xpath)


_USED: list[str] = []  # the executables this process loaded or compiled, in order (file names)
_PREFETCHED: dict = {}  # file name -> Future of its executable


def prefetch(tag: str):
    """Start loading, in a background thread, the executables a process of the same ``tag`` (e.g.
    the problem file's text and the method) used last time, and keep the list of those this
    process uses for the next one (written at exit).

    Why: a small problem's executables take 0.3 - 0.4 s to load (power T = 1.741: 10 programs,
    segment_jacobians 0.2 s of it), and loading them mostly releases the GIL, so it overlaps with
    the imports that come after the problem is read (SciPy's integrate, about 0.5 s). A list that
    no longer fits (another structure) costs only a background load: a program whose executable
    was not prefetched is loaded when first called, as always."""
    directory = _directory()
    if directory is None or _PREFETCH_TAG or not _serialization_available():
        return
    index = directory / f"prefetch-{hashlib.sha256(repr((_source_hash(), tag)).encode()).hexdigest()[:32]}.txt"
    _PREFETCH_TAG.append(index)
    try:
        names = index.read_text().split()
    except OSError:
        names = []
    atexit.register(_write_prefetch_list, index, names)
    names = [n for n in names if (directory / n).is_file()]
    if not names:
        return
    _host_key()  # the backend, started here in the main thread
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="lowthrust-prefetch")
    for n in names:
        _PREFETCHED[n] = pool.submit(_load_executable, directory / n)
    pool.shutdown(wait=False)


_PREFETCH_TAG: list[Path] = []


def _write_prefetch_list(index: Path, before: list[str]):
    used = list(dict.fromkeys(_USED))
    if used and used != before:
        _atomic_write(index, ("\n".join(used) + "\n").encode())


def _compiled_afresh(lowered):
    """``lowered.compile()`` with JAX's compile cache off (module docstring: an executable from that
    cache cannot be serialised again); None where this JAX offers no way to do that."""
    try:
        from jax._src import compilation_cache
        from jax._src import config as jax_config

        state = jax_config.enable_compilation_cache
        # JAX decides once per process, at its first compilation, whether its cache is used: decide
        # it now, with the cache on, or compiling the first program here would turn it off for good
        compilation_cache.is_cache_used(jax.devices()[0].client)
    except (ImportError, AttributeError):
        return None
    with state(False):  # a thread-local setting
        return lowered.compile()


def _compile_and_keep(jitted, args, xpath: Path):
    """The executable of ``jitted`` for ``args``, kept at ``xpath``; ``jitted`` itself where the
    program cannot be compiled ahead or serialised (it then goes through JAX's compile cache)."""
    import pickle

    from jax.experimental import serialize_executable

    unserialisable = xpath.with_suffix(".unserialisable")
    if unserialisable.exists():  # found out before: JAX's own cache keeps this one
        return jitted
    try:
        compiled = _compiled_afresh(jitted.lower(*args))
    except Exception:  # noqa: BLE001
        return jitted
    if compiled is None:
        return jitted
    try:
        blob = pickle.dumps(serialize_executable.serialize(compiled))
    except Exception:  # noqa: BLE001  (e.g. constants the serialisation does not carry)
        # compiled with JAX's cache off, so not in it either: say so on disk, or every later
        # process would compile this program again from scratch
        _atomic_write(unserialisable, b"")
        return compiled
    _COUNTS["executables_compiled"] += 1
    _atomic_write(xpath, blob)
    _USED.append(xpath.name)
    return compiled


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
