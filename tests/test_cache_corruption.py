"""The store of exported programs and Hopf guesses heals itself: a damaged, swapped or wrong
entry is dropped with one warning line and rebuilt, and the answer is the same.

A tiny jitted function stands in for the branch program (the store is generic), and the Hopf
guess is built by a stub, so nothing here compiles a wing-rock program.
"""

import io
import json
import logging
import math
import subprocess
import sys
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wingrock_jax import program_store as ps
from wingrock_jax.wingrock import branch_program as bp

from .fakes import child_env, fill_disk

pytest.importorskip("flatbuffers")  # jax.export's serialisation needs it (a package dependency)

PIPES = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
SPECS = [jax.ShapeDtypeStruct((3,), np.float32)] * 2
X = np.array([1.0, 2.0, 3.0], np.float32)
Y = np.array([0.5, -1.0, 4.0], np.float32)


def small(x, y):
    return {"product": x * y, "parts": [x + y, jnp.sum(x)]}


def other(x):
    return {"product": 2.0 * x, "parts": [x, jnp.sum(x)]}


def _answer(call):
    out = call(X, Y)
    return np.asarray(out["product"]), np.asarray(out["parts"][0]), float(out["parts"][1])


def _dropped(caplog):
    return [r for r in caplog.records if "dropped stored entry" in r.getMessage()]


@pytest.fixture
def stored(tmp_path):
    """The small program stored once in tmp_path; (file, answer)."""
    answer = _answer(ps.stored_program(tmp_path, "t", "k1", small, SPECS))
    (file,) = tmp_path.glob("t-k1.jxp")
    return file, answer


def _reload(tmp_path, caplog, key="k1", fn=small, specs=SPECS):
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="wingrock_jax"):
        return ps.stored_program(tmp_path, "t", key, fn, specs)


def test_a_good_entry_is_loaded_without_warning(tmp_path, stored, caplog):
    file, answer = stored
    call = _reload(tmp_path, caplog)
    assert not caplog.records
    assert all(np.array_equal(a, b) for a, b in zip(_answer(call), answer))
    assert isinstance(call.__self__, jax.export.Exported)  # loaded, not traced again


@pytest.mark.parametrize(
    "damage, reason",
    [
        (lambda data: data[: len(data) // 2], "truncated"),
        (lambda data: data[:-200] + bytes(b ^ 0xFF for b in data[-200:-136]) + data[-136:], "checksum"),
        (lambda data: b"\x80\x04pickle of an older release", "not a store entry"),
        (lambda data: data[:40] + b"{garbled" + data[60:], "header"),
    ],
    ids=["truncated", "64 flipped bytes", "old pickle format", "damaged header"],
)
def test_a_damaged_entry_is_dropped_once_and_rebuilt(tmp_path, stored, caplog, damage, reason):
    file, answer = stored
    file.write_bytes(damage(file.read_bytes()))
    call = _reload(tmp_path, caplog)
    (warning,) = _dropped(caplog)
    assert reason in warning.getMessage() and "\n" not in warning.getMessage()
    assert all(np.array_equal(a, b) for a, b in zip(_answer(call), answer))
    assert ps.read_entry(file, "k1") is not None  # rebuilt and stored again, whole
    _reload(tmp_path, caplog)
    assert not caplog.records  # and healthy from then on


def test_swapped_entries_are_each_dropped_and_rebuilt(tmp_path, stored, caplog):
    file, answer = stored
    other_specs = SPECS[:1]
    ps.stored_program(tmp_path, "t", "k2", other, other_specs)
    file2 = tmp_path / "t-k2.jxp"
    a, b = file.read_bytes(), file2.read_bytes()
    file.write_bytes(b)
    file2.write_bytes(a)
    call = _reload(tmp_path, caplog)
    assert len(_dropped(caplog)) == 1 and "holds the entry 'k2'" in _dropped(caplog)[0].getMessage()
    assert all(np.array_equal(x, y) for x, y in zip(_answer(call), answer))
    call2 = _reload(tmp_path, caplog, "k2", other, other_specs)
    assert len(_dropped(caplog)) == 1
    np.testing.assert_array_equal(call2(X)["product"], 2.0 * X)


def test_an_entry_of_other_shapes_under_the_key_is_dropped(tmp_path, caplog):
    """A readable entry with the right key and checksum but another program inside."""
    exported = jax.export.export(jax.jit(other))(*SPECS[:1])
    ps.write_entry(tmp_path / "t-k1.jxp", "k1", exported.serialize())
    call = _reload(tmp_path, caplog)
    (warning,) = _dropped(caplog)
    assert "input shapes" in warning.getMessage()
    np.testing.assert_array_equal(call(X, Y)["product"], X * Y)


def test_a_full_disk_costs_the_store_not_the_answer(tmp_path, caplog, monkeypatch):
    fill_disk(monkeypatch, room=500)
    call = _reload(tmp_path, caplog)
    assert any("could not store" in r.getMessage() for r in caplog.records)
    np.testing.assert_array_equal(call(X, Y)["product"], X * Y)
    assert list(tmp_path.iterdir()) == []  # no entry, no orphan temporary file


# --------------------------------------------------------------------------- Hopf guess

N = 6
LAM = math.radians(13.461465877)


def _stub_hopf(calls):
    def wing_rock_hopf(model):
        calls.append(model)
        q = np.linspace(1.0, 2.0, N) * (1.0 + 0.5j)
        return types.SimpleNamespace(
            point=types.SimpleNamespace(x=np.zeros(N), lam=np.float64(LAM), frequency=np.float64(2.313004027), q=q)
        )

    return wing_rock_hopf


@pytest.fixture
def guess_store(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(bp, "store_dir", lambda: tmp_path)
    monkeypatch.setattr(bp, "wing_rock_hopf", _stub_hopf(calls))
    bp.shared_guess.cache_clear()
    first = bp.shared_guess("augmented")
    (file,) = tmp_path.glob("hopf-augmented-*.npz")
    yield file, first, calls
    bp.shared_guess.cache_clear()


def _guess_again(caplog):
    bp.shared_guess.cache_clear()
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="wingrock_jax"):
        return bp.shared_guess("augmented")


def _same(a, b):
    return all(np.array_equal(np.asarray(u), np.asarray(v)) for u, v in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_a_stored_guess_is_reused(guess_store, caplog):
    file, first, calls = guess_store
    assert _same(_guess_again(caplog), first) and calls == ["augmented"] and not caplog.records


def test_a_truncated_guess_is_rebuilt(guess_store, caplog):
    file, first, calls = guess_store
    file.write_bytes(file.read_bytes()[:100])
    assert _same(_guess_again(caplog), first)
    assert len(_dropped(caplog)) == 1 and calls == ["augmented", "augmented"]


def test_a_flipped_guess_is_rebuilt(guess_store, caplog):
    file, first, calls = guess_store
    data = bytearray(file.read_bytes())
    data[-150:-86] = bytes(b ^ 0x55 for b in data[-150:-86])
    file.write_bytes(bytes(data))
    assert _same(_guess_again(caplog), first)
    assert len(_dropped(caplog)) == 1 and "checksum" in _dropped(caplog)[0].getMessage()


@pytest.mark.parametrize(
    "values, reason",
    [
        (dict(lam=np.float64(math.radians(25.0))), "out of range"),
        (dict(omega=np.float64(np.nan)), "non-finite"),
        (dict(x=np.zeros(4)), "shapes"),
    ],
    ids=["alpha 25 deg", "nan frequency", "wrong shape"],
)
def test_a_readable_guess_with_a_wrong_value_is_rebuilt(guess_store, caplog, values, reason):
    """Right key, right checksum, wrong content: the value check catches it before use."""
    file, first, calls = guess_store
    good = {
        "x": np.asarray(first.x),
        "lam": np.asarray(first.lam),
        "omega": np.asarray(first.omega),
        "q": np.asarray(first.q),
    }
    buffer = io.BytesIO()
    np.savez(buffer, **(good | values))
    key = file.stem
    ps.write_entry(file, key, buffer.getvalue())
    assert _same(_guess_again(caplog), first)
    (warning,) = _dropped(caplog)
    assert reason in warning.getMessage()


# --------------------------------------------------------------------------- a cache that cannot be written

FULL_CACHE = """
import errno, pathlib, sys
import pytest
from tests.fakes import fill_disk
from wingrock_jax.cli import main

cache = sys.argv[1]
write_bytes = pathlib.Path.write_bytes

def full(path, data):  # JAX's cache entries (jax._src.lru_cache writes them so)
    if str(path).startswith(cache):
        raise OSError(errno.ENOSPC, "No space left on device")
    return write_bytes(path, data)

pathlib.Path.write_bytes = full
fill_disk(pytest.MonkeyPatch(), room=0)  # the program store's entries (through wingrock_jax.outputs)
sys.exit(main(["hopf", "--model", "lateral", "--json", "-"]))
"""


@pytest.mark.slow
def test_a_cache_that_cannot_be_written_costs_one_line(tmp_path):
    """A read-only cache folder (/proc: no file can be created in it, also as root, for whom
    permission bits do not count) and a full one (every write of a cache entry fails with
    ENOSPC: JAX's and the program store's writes are replaced, the disk is not really full):
    one line on stderr each, and the Hopf point right. Both run at once (each compiles cold)."""
    full = tmp_path / "full"
    runs = {
        "read-only": subprocess.Popen(
            [sys.executable, "-m", "wingrock_jax.cli", "hopf", "--model", "lateral", "--json", "-"],
            env=child_env(WINGROCK_JAX_CACHE="/proc"),
            **PIPES,
        ),
        "full": subprocess.Popen(
            [sys.executable, "-c", FULL_CACHE, str(full)], env=child_env(WINGROCK_JAX_CACHE=str(full)), **PIPES
        ),
    }
    for name, proc in runs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, (name, err)
        assert err.splitlines() == ["wingrock-jax: compilation cache not writable: running without it"], name
        assert json.loads(out)["alpha_deg"] == pytest.approx(13.461465877, abs=1e-8), name
    assert [p.name for p in full.rglob("*") if p.is_file()] == []  # nothing was written
