"""Process-wide JAX settings the package relies on.

float64 is switched on before any array is created (in float32 a shooting orbit closes only to
~3e-7, see ``shared/jax-notes.md``). The persistent compilation cache is switched on so that a
fresh ``wingrock`` process reuses the programs compiled by earlier ones; its folder is
``$WINGROCK_JAX_CACHE`` (default ``~/.cache/wingrock-jax/xla``), and ``WINGROCK_JAX_CACHE=off``
disables it. A cache directory the user configured in JAX already is left alone.
"""

import os

import jax

jax.config.update("jax_enable_x64", True)


def _enable_compilation_cache() -> None:
    choice = os.environ.get("WINGROCK_JAX_CACHE", "")
    if choice.lower() in {"off", "0", "false", "none"}:
        return
    if jax.config.jax_compilation_cache_dir:
        return
    path = choice or os.path.join(os.path.expanduser("~"), ".cache", "wingrock-jax", "xla")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", path)
    # Cache every program, also the small ones: a CLI run is made of many quick compilations.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


_enable_compilation_cache()
