"""Process-wide JAX settings the package relies on: float64 and the persistent compilation cache.

float64 must be on before any array is created (in float32 a shooting orbit closes only to
~3e-7). The persistent compilation cache lets a fresh process reuse the programs compiled by
earlier ones; its folder is ``$WINGROCK_JAX_CACHE`` (default ``~/.cache/wingrock-jax/xla``), and
``WINGROCK_JAX_CACHE=off`` disables it. A cache folder the user configured in JAX already is
left alone.

A cache folder that cannot be written costs one line on stderr, :data:`NOT_WRITABLE`, and the
run goes on without the cache (results do not depend on it): a folder that cannot be created or
written to is found before JAX starts (a probe file), and a write that fails later (a full disk)
turns the cache off at the first failure, instead of JAX's warning for every program.

:func:`configure` runs when the package is imported. It does not import JAX: if JAX is not
loaded yet it sets the environment variables JAX reads when it is (so ``wingrock --help`` and
argument errors never wait for JAX); if JAX is loaded already it updates ``jax.config``.
"""

import os
import sys
import tempfile
import threading
import warnings

_OFF = {"off", "0", "false", "none"}
NOT_WRITABLE = "compilation cache not writable: running without it"
JAX_WRITE_ERROR = "Error writing persistent compilation cache entry"  # JAX's warning, one per program
_said = threading.Lock()  # held once the line is printed: printed once, also from several threads


def _default_cache_dir() -> str | None:
    choice = os.environ.get("WINGROCK_JAX_CACHE", "")
    if choice.lower() in _OFF:
        return None
    return choice or os.path.join(os.path.expanduser("~"), ".cache", "wingrock-jax", "xla")


def _settings(path: str | None) -> dict:
    settings = {"jax_enable_x64": True}
    if path is not None:
        # Cache every program, also the small ones: a CLI run is made of many quick compilations.
        settings |= {
            "jax_compilation_cache_dir": path,
            "jax_persistent_cache_min_compile_time_secs": 0.0,
            "jax_persistent_cache_min_entry_size_bytes": 0,
        }
    return settings


def writable_folder(path) -> OSError | None:
    """None if ``path`` is (or can be made) a folder this process can write a file in (tried by
    creating and removing a probe file: permission bits do not tell for root or a read-only
    mount), else the error."""
    try:
        os.makedirs(path, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        return err
    return None


def cache_not_writable() -> None:
    """Print :data:`NOT_WRITABLE` (once per process) and turn JAX's persistent cache off for the
    programs compiled from now on (with it the program store, which lives in the cache folder)."""
    if _said.acquire(blocking=False):
        print(f"wingrock-jax: {NOT_WRITABLE}", file=sys.stderr, flush=True)
    jax = sys.modules.get("jax")
    if jax is not None:  # else JAX is not configured with the folder (configure)
        jax.config.update("jax_enable_compilation_cache", False)


def _watch_cache_writes() -> None:
    """Let JAX's warning of a failed cache write call :func:`cache_not_writable` instead of being
    shown (one per program otherwise); every other warning is shown as before."""
    shown = warnings.showwarning
    if getattr(shown, "watches_cache_writes", False):
        return

    def show(message, category, filename, lineno, file=None, line=None):
        if str(message).startswith(JAX_WRITE_ERROR):
            cache_not_writable()
            return
        shown(message, category, filename, lineno, file, line)

    show.watches_cache_writes = True
    warnings.showwarning = show


def configure() -> None:
    """float64 on, and the compilation cache in its folder (module docstring)."""
    path = _default_cache_dir()
    jax = sys.modules.get("jax")
    user_dir = os.environ.get("JAX_COMPILATION_CACHE_DIR") or (jax is not None and jax.config.jax_compilation_cache_dir)
    if path is not None and not user_dir:
        if writable_folder(path) is None:
            _watch_cache_writes()
        else:
            cache_not_writable()
            path = None
    settings = _settings(None if user_dir else path)
    if jax is None:
        for name, value in settings.items():
            os.environ[name.upper()] = str(value)
    else:
        for name, value in settings.items():
            jax.config.update(name, value)


_LICM_OFF = "--xla_disable_hlo_passes=while-loop-invariant-code-motion"


def favour_compile_time() -> bool:
    """For a short-lived process that compiles more than it computes (one ``wingrock`` command):
    switch off XLA's while-loop invariant code motion through ``XLA_FLAGS``. In the shooting
    programs that pass hoists every parameter-dependent stage coefficient out of the integration
    loop as a separate loop-carried value: without it the whole-branch program compiles about
    20 % faster and its executable is 16 % smaller (faster to load from the cache), while a
    branch runs about 25 % slower. So the library
    leaves the pass on, and the commands that compute a few branches switch it off.

    Returns whether the flag was set: not when the user's ``XLA_FLAGS`` name passes already, nor
    once JAX is imported (its backend may have read the flags; the process holds its setting).
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_disable_hlo_passes" in flags or "jax" in sys.modules:
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {_LICM_OFF}".strip()
    return True


def use_cache_dir(path) -> str:
    """Point JAX's persistent compilation cache at ``path`` (created if missing) for the programs
    compiled from now on; returns the resolved folder. ``ValueError`` if it cannot be created or
    written to (the folder was chosen explicitly: ``--cache-dir``)."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    path = os.path.abspath(os.path.expanduser(str(path)))
    err = writable_folder(path)
    if err is not None:
        raise ValueError(f"cache-dir must be a writable directory, got {path!r} ({err.strerror})") from None
    _watch_cache_writes()
    os.environ["WINGROCK_JAX_CACHE"] = path
    for name, value in (_settings(path) | {"jax_enable_compilation_cache": True}).items():
        jax.config.update(name, value)
    compilation_cache.reset_cache()
    return path


def core_count() -> int:
    """The CPU cores this process may run on (its affinity mask, else ``os.cpu_count()``)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def use_all_cores(n: int | None = None) -> int:
    """One JAX CPU device per core (or ``n`` devices), so that a batched sweep shards its batch
    over every core.

    XLA:CPU runs one device's program on about one core. The one line for a script or notebook,
    before its first JAX computation::

        import wingrock_jax; wingrock_jax.use_all_cores()

    It sets JAX's ``jax_num_cpu_devices`` (through the environment when JAX is not imported
    yet).

    **Arguments:**
    - ``n``: the number of devices, an integer in [1, 4096] (a string such as the CLI's
      ``--devices`` is read as one); ``None`` for one per core.

    **Returns:** the device count set; 0 when nothing was changed: the user chose already
    (``--xla_force_host_platform_device_count`` in ``XLA_FLAGS``, or ``JAX_NUM_CPU_DEVICES``),
    or JAX's backend has started (the process holds the devices it has).

    **Raises:** ``ValueError`` (one line) unless ``n`` is an integer in [1, 4096].
    """
    count = core_count() if n is None else _device_count(n)
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", "") or "JAX_NUM_CPU_DEVICES" in os.environ:
        return 0
    jax = sys.modules.get("jax")
    if jax is None:
        os.environ["JAX_NUM_CPU_DEVICES"] = str(count)
        return count
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # the backend has started
        return 0
    return count


def _device_count(n) -> int:
    try:
        count = None if isinstance(n, (bool, float)) else int(n)
    except (TypeError, ValueError):
        count = None
    if count is None or not 1 <= count <= 4096:
        raise ValueError(f"devices (CPU devices) must be an integer in [1, 4096], got {n!r}")
    return count
