"""A pytest plugin for ``suite.py``: where the suite's time goes, test by test.

Loaded with ``-p suite_profile`` (``benchmarks/`` on ``PYTHONPATH``) into every xdist worker, it
listens to JAX's monitoring events and adds up, per test (setup, call and teardown together),
the wall seconds pytest reports and the seconds of jaxpr tracing, lowering to StableHLO and XLA
compiling of the programs that test builds, each by program name. Programs compiled by a
subprocess of a test (a fresh ``wingrock`` process) are not seen; their time is in the test's
wall seconds. At the end of the session each worker writes ``PROFILE_DIR/worker-NAME.json``
(``SUITE_PROFILE_DIR``): ``{nodeid: {"wall": s, "trace": {program: s}, "lower": {...},
"compile": {...}}}``.
"""

import collections
import json
import os
from pathlib import Path

EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
    "/jax/core/compile/backend_compile_duration": "compile",
}
_current = ["(before the first test)"]
_tests: dict = collections.defaultdict(lambda: {"wall": 0.0, **{k: collections.Counter() for k in EVENTS.values()}})


def _listen(event: str, duration: float, **kwargs) -> None:
    kind = EVENTS.get(event)
    if kind is not None:
        _tests[_current[0]][kind][str(kwargs.get("fun_name", "?"))] += duration


def pytest_configure(config) -> None:
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_listen)


def pytest_runtest_protocol(item, nextitem) -> None:
    _current[0] = item.nodeid  # where the tests run: in each worker (the controller only reports)
    _tests[item.nodeid]  # noqa: B018 (the defaultdict's entry: a test that compiles nothing has one too)


def pytest_runtest_logreport(report) -> None:
    if report.nodeid in _tests:
        _tests[report.nodeid]["wall"] += report.duration


def pytest_sessionfinish(session) -> None:
    folder = os.environ.get("SUITE_PROFILE_DIR")
    if folder and _tests:
        name = os.environ.get("PYTEST_XDIST_WORKER", "main")
        Path(folder, f"worker-{name}.json").write_text(json.dumps(_tests))
