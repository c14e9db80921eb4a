"""JAX set-up shared by the whole package: float64 everywhere and a persistent compile cache.

Imported first by ``lowthrust/__init__.py`` so that no array is ever created in float32.
The cache lives in ``$LOWTHRUST_CACHE`` (default ``~/.cache/lowthrust/jax``); repeated runs of the
same problem then skip XLA compilation.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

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
