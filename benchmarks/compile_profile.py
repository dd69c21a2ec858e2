"""Compile cost per program: trace seconds, XLA compile CPU seconds and executable MB of every
program a process compiles.

    python benchmarks/compile_profile.py --out FILE -- WINGROCK-ARGS...

runs ``wingrock WINGROCK-ARGS`` in this process with a :class:`CompileProfile` installed and
writes its programs as JSON to FILE (``benchmarks/startup.py`` runs it in a fresh process per
command, with an empty compilation cache).

A :class:`CompileProfile` listens to JAX's monitoring events for the trace of each jitted
function (``/jax/core/compile/jaxpr_trace_duration`` time spans, keyed by the function's name;
a trace inside another one, a nested ``jit``, is counted in the outer one only) and wraps
JAX's compile step (``jax._src.compiler.compile_or_get_cached``, keyed by the module name,
``jit_`` + the function's name) for the process CPU seconds it takes (all threads of the
process: XLA compiles on several), its wall seconds, whether it was read from the persistent
cache, and the size of the executable (``LoadedExecutable.serialize()``: the CPU object code
with its HLO; XLA's CPU client reports no generated-code size). Programs of one name are summed
(count says how many). A function traced but compiled under another name (``jax.export``
traces it, the compiled module is ``jit_call_exported``) is a row of its own with count 0 and
its trace seconds.
"""

import json
import sys
import threading
import time
from pathlib import Path

import jax
from jax._src import compiler, dispatch
from jax._src import monitoring as jax_monitoring

TRACE_EVENT = dispatch.JAXPR_TRACE_EVENT
CACHE_HIT_EVENT = "/jax/compilation_cache/cache_hits"


class CompileProfile:
    """Collects, while installed, the trace and compile cost of every program (see the module)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._spans: list[tuple[str, float, float, int]] = []  # (function, start, end, thread)
        self._compiles: dict[str, dict] = {}
        self._hits = 0
        self._original = None

    def _on_span(self, event, start, end, **kwargs):
        if event == TRACE_EVENT:
            with self._lock:
                self._spans.append((str(kwargs.get("fun_name", "?")), start, end, threading.get_ident()))

    def _traces(self) -> dict[str, float]:
        """Trace seconds per function name, of the traces not inside another trace."""
        spans = sorted(self._spans, key=lambda s: (s[3], s[1], -s[2]))
        traces, outer_end = {}, {}
        for name, start, end, thread in spans:
            if end <= outer_end.get(thread, float("-inf")):
                continue  # nested in an outer trace of this thread: its time is in that one
            outer_end[thread] = end
            traces[name] = traces.get(name, 0.0) + (end - start)
        return traces

    def _on_event(self, event, **kwargs):
        if event == CACHE_HIT_EVENT:
            with self._lock:
                self._hits += 1

    def _compile(self, backend, computation, *args, **kwargs):
        name = str(computation.operation.attributes["sym_name"]).strip('"')
        hits, cpu, wall = self._hits, time.process_time(), time.perf_counter()
        executable = self._original(backend, computation, *args, **kwargs)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        size = len(executable.serialize())
        with self._lock:
            entry = self._compiles.setdefault(
                name, {"count": 0, "compile_cpu_s": 0.0, "compile_wall_s": 0.0, "mb": 0.0}
            )
            entry["count"] += 1
            entry["compile_cpu_s"] += cpu
            entry["compile_wall_s"] += wall
            entry["mb"] += size / 1e6
            entry["cached"] = entry.get("cached", True) and self._hits > hits
        return executable

    def install(self) -> "CompileProfile":
        if self._original is not None:
            raise RuntimeError("this CompileProfile is installed already")
        jax_monitoring.register_event_time_span_listener(self._on_span)
        jax.monitoring.register_event_listener(self._on_event)
        self._original = compiler.compile_or_get_cached
        compiler.compile_or_get_cached = self._compile
        return self

    def uninstall(self) -> None:
        if self._original is None:
            return
        compiler.compile_or_get_cached = self._original
        self._original = None
        jax_monitoring.unregister_event_time_span_listener(self._on_span)
        jax.monitoring.unregister_event_listener(self._on_event)

    def __enter__(self):
        return self.install()

    def __exit__(self, *exc):
        self.uninstall()

    def programs(self) -> list[dict]:
        """One dict per compiled program name, largest compile first: ``name``, ``count``,
        ``trace_s`` (the traces of the function of that name), ``compile_cpu_s``,
        ``compile_wall_s``, ``mb`` (executable), ``cached`` (every compile a cache read); then
        one per function traced but compiled under no name of its own (count 0)."""
        with self._lock:
            traces = self._traces()
            rows = []
            for name, entry in self._compiles.items():
                rows.append({"name": name, "trace_s": traces.pop(name.removeprefix("jit_"), 0.0), **entry})
        rows.sort(key=lambda r: -r["compile_cpu_s"])
        empty = {"count": 0, "compile_cpu_s": 0.0, "compile_wall_s": 0.0, "mb": 0.0, "cached": False}
        traced_only = [{"name": name, "trace_s": t, **empty} for name, t in traces.items()]
        return rows + sorted(traced_only, key=lambda r: -r["trace_s"])


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (["-h"], ["--help"]):
        print("usage: compile_profile.py --out FILE -- WINGROCK-ARGS...")
        return 0
    if len(argv) < 3 or argv[0] != "--out" or argv[2] != "--":
        raise SystemExit("usage: compile_profile.py --out FILE -- WINGROCK-ARGS...")
    out, args = Path(argv[1]), argv[3:]
    from wingrock_jax import cli

    with CompileProfile() as profile:
        status = cli.main(args)
    out.write_text(json.dumps(profile.programs(), indent=2) + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
