"""A sweep over 2 processes on JAX's distributed runtime equals the single-process sweep.

Two processes on localhost, each with two CPU devices (as `wingrock sweep` sets one per core),
join through ``jax.distributed.initialize`` (CPU collectives by gloo) and run one sweep of 16
members in chunks of 8: each process computes its share on its own two devices, one 4-member
block per device at a time (the worker threads of a one-process sweep on several devices), and
the chunks are gathered to both. The records equal the single-process, single-device sweep's.
"""

import json
import os
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from wingrock_jax.wingrock import sweep

# None loses its small cycle at a torus point (ω >= 5.07 does): no jump simulation to compile in
# three processes; the records of simulated jumps are tested in test_stability_loss.py.
MEMBERS = [4.8, 4.5, 4.2, 5.0, 4.6, 4.4, 4.9, 4.3, 4.25, 4.35, 4.45, 4.55, 4.65, 4.75, 4.85, 4.95]

CHILD = textwrap.dedent(
    """
    import json, sys
    import jax
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=sys.argv[1], num_processes=2, process_id=int(sys.argv[2]))
    from wingrock_jax.wingrock import sweep
    res = sweep(json.loads(sys.argv[3]), chunk_size=8)
    assert jax.process_count() == 2 and len(jax.local_devices()) == 2
    json.dump({"process": jax.process_index(), "devices": len(jax.devices()), "records": res.records(),
               "count": res.raw.count.tolist()}, sys.stdout)
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _assert_same(a, b, where=""):
    if isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=0, abs=1e-12) or (a != a and b != b), where
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}.{i}")
    else:
        assert a == b, where


@pytest.mark.slow
def test_two_processes_equal_one():
    address = f"127.0.0.1:{_free_port()}"
    env = dict(os.environ, JAX_PLATFORMS="cpu", JAX_NUM_CPU_DEVICES="2")
    env.pop("XLA_FLAGS", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, address, str(i), json.dumps(MEMBERS)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    outs = []
    try:
        for p in procs:
            out, err = p.communicate(timeout=900)
            assert p.returncode == 0, err[-3000:]
            outs.append(json.loads(out.strip().splitlines()[-1]))  # gloo prints a line first
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    # The single-process sweep, in chunks of the same 4-member program.
    want = sweep(MEMBERS, chunk_size=4)
    want_records = json.loads(json.dumps(want.records(), default=float))
    for out in outs:
        assert out["devices"] == 4  # each process sees all four devices, computes on its own two
        assert [r["params"]["omega"] for r in out["records"]] == MEMBERS
        np.testing.assert_array_equal(out["count"], want.raw.count)
        _assert_same(out["records"], want_records)
    assert sorted(o["process"] for o in outs) == [0, 1]
