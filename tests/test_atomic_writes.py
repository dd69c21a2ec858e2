"""Every file is written whole or not at all: a full disk (simulated, :func:`tests.fakes.fill_disk`)
gives one line naming the file and exit code 1, leaves the old file as it was and no temporary
file; ``reproduce`` replaces its folder as a whole. Computations are stubbed: nothing compiles."""

import json
import os
import signal
import stat
import threading
import types
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from wingrock_jax import outputs
from wingrock_jax.cli import main
from wingrock_jax.commands.common import write_json
from wingrock_jax.commands.sweep import write_csv
from wingrock_jax.wingrock import _reproduce as rp

from . import fakes
from .fakes import fill_disk, replace_everywhere

# one record of ``wingrock sweep`` (no fold found), for the writers' tests
SWEEP_RECORD = {
    "params": {"omega": 4.8, "delta": 0.2, "eps": 1.0},
    "folds": [],
    "hopf": None,
    "hysteresis_width_deg": None,
    "jump": False,
    "jump_size_deg": None,
    "termination": "ok",
}


def _stub_hopf(monkeypatch, lam_deg=13.461465877):
    hopf = types.SimpleNamespace(alpha_deg=lam_deg, frequency_rad_s=2.313004027, lyapunov_coefficient=-0.1042)
    replace_everywhere(monkeypatch, "wingrock_jax.wingrock.problem", "wing_rock_hopf", lambda *a, **k: hopf)


def _names(folder: Path):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("old", [None, "old contents\n"])
def test_full_disk_in_a_command(monkeypatch, capsys, tmp_path, old):
    target = tmp_path / "o.json"
    if old is not None:
        target.write_text(old)
    _stub_hopf(monkeypatch)
    fill_disk(monkeypatch, room=40)
    assert main(["hopf", "--json", str(target)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"wingrock hopf: error: {target}: No space left on device"
    assert _names(tmp_path) == ([] if old is None else ["o.json"])  # no partial file, no *.tmp
    if old is not None:
        assert target.read_text() == old


def test_json_is_strict_and_whole(monkeypatch, tmp_path):
    target = tmp_path / "o.json"
    write_json({"a": 1.5, "b": [float("nan"), 2.0], "c": {"d": float("inf")}}, str(target))
    record = json.loads(target.read_text(), parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))
    assert record == {"a": 1.5, "b": [None, 2.0], "c": {"d": None}, "non_finite": ["b.0", "c.d"]}


def test_csv_on_a_full_disk(monkeypatch, tmp_path):
    rec = dict(SWEEP_RECORD)
    target = tmp_path / "s.csv"
    write_csv([rec] * 50, target)
    whole = target.read_text()
    assert whole.count("\n") == 51
    fill_disk(monkeypatch, room=200)
    with pytest.raises(OSError, match="No space left") as err:
        write_csv([rec] * 60, target)
    assert err.value.filename == str(target)
    assert target.read_text() == whole and _names(tmp_path) == ["s.csv"]


def test_branch_csv_on_a_full_disk(monkeypatch, tmp_path):
    """``wingrock branch --csv``'s writer: whole or not at all, as every other output."""
    import numpy as np

    from wingrock_jax import Branch
    from wingrock_jax.wingrock.records import write_branch_csv

    n, k = 40, 4  # points, states of the lateral model
    branch = Branch(
        *(np.ones(n), np.ones(n), np.ones((n, k)), np.ones((n, k)), np.ones((n, k), complex)),
        *(np.ones(n, bool), np.ones(n), [], "done", ("beta", "phi", "p", "r")),
    )
    target = tmp_path / "b.csv"
    write_branch_csv(branch, target, "lateral")
    whole = target.read_text()
    assert whole.count("\n") == n + 1
    fill_disk(monkeypatch, room=500)
    with pytest.raises(OSError, match="No space left") as err:
        write_branch_csv(branch, target, "lateral")
    assert err.value.filename == str(target)
    assert target.read_text() == whole and _names(tmp_path) == ["b.csv"]


def test_figures_keep_their_format_and_are_atomic(monkeypatch, tmp_path):
    fig = Figure()
    fig.add_subplot().plot([0, 1], [1, 0])
    outputs.save_figure(fig, tmp_path / "f.pdf")
    outputs.save_figure(fig, tmp_path / "f.png")
    assert (tmp_path / "f.pdf").read_bytes()[:4] == b"%PDF"
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fill_disk(monkeypatch, room=1000)
    with pytest.raises(OSError):
        outputs.save_figure(fig, tmp_path / "g.svg")
    assert _names(tmp_path) == ["f.pdf", "f.png"]


def test_an_interrupted_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "t.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with outputs.atomic_file(target) as fh:
            fh.write("half of the new")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and _names(tmp_path) == ["t.txt"]


def test_atomic_files_get_ordinary_permissions(tmp_path):
    outputs.write_text(tmp_path / "p.txt", "x")
    assert (tmp_path / "p.txt").stat().st_mode & 0o777 == 0o666 & ~outputs._UMASK


# --------------------------------------------------------------------------- reproduce --out


def _old_set(folder: Path):
    folder.mkdir()
    for name in ("fig01_root_locus.png", "fig02_basic_peak_roll.png", "summary.json"):
        (folder / name).write_text(f"old {name}")
    return {p.name: p.read_text() for p in folder.iterdir()}


def _stub_reproduce(monkeypatch, fail_at: int | None = None, error=KeyboardInterrupt):
    """reproduce() with its computation and figures stubbed: write_figures writes three files
    and raises ``error`` before the file numbered ``fail_at``."""

    def write_figures(res, out, fmt):
        paths = []
        for k in range(3):
            if k == fail_at:
                raise error()
            path = Path(out) / f"fig{k + 1:02d}_new.{fmt}"
            path.write_text("new")
            paths.append(path)
        return paths

    monkeypatch.setattr(rp, "compute", lambda console, chunk_size: types.SimpleNamespace(timings={}))
    monkeypatch.setattr(rp, "write_figures", write_figures)
    monkeypatch.setattr(rp, "summary", lambda res: {"timings_s": {}, "value": float("nan")})
    monkeypatch.setattr(rp, "print_table", lambda record, console: None)


def test_reproduce_replaces_the_old_set_as_a_whole(monkeypatch, tmp_path):
    out = tmp_path / "out"
    _old_set(out)
    _stub_reproduce(monkeypatch)
    rp.reproduce(out)
    assert _names(out) == ["fig01_new.png", "fig02_new.png", "fig03_new.png", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["value"] is None and summary["non_finite"] == ["value"]
    assert _names(tmp_path) == ["out"]  # no staging or old folder left


@pytest.mark.parametrize("error", [KeyboardInterrupt, MemoryError])
def test_an_interrupted_reproduce_leaves_the_old_set_whole(monkeypatch, tmp_path, error):
    out = tmp_path / "out"
    old = _old_set(out)
    _stub_reproduce(monkeypatch, fail_at=1, error=error)
    with pytest.raises(error):
        rp.reproduce(out)
    assert {p.name: p.read_text() for p in out.iterdir()} == old
    assert _names(tmp_path) == ["out"]


def test_reproduce_on_a_full_disk(monkeypatch, capsys, tmp_path):
    out = tmp_path / "out"
    old = _old_set(out)
    _stub_reproduce(monkeypatch)
    fill_disk(monkeypatch, room=5)  # the summary (written by outputs) does not fit
    assert main(["reproduce", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "No space left on device" in err and "summary.json" in err
    assert {p.name: p.read_text() for p in out.iterdir()} == old
    assert _names(tmp_path) == ["out"]


@pytest.mark.parametrize("after", [1, 2], ids=["old set moved aside", "new set in place"])
def test_an_interrupt_inside_the_swap_keeps_one_whole_set(monkeypatch, tmp_path, after):
    """Ctrl-C just after the first rename of the swap (the old set moved aside, the new one not
    yet in place) or just after the second: a hook on os.replace makes it deterministic. One
    complete set is left, old or new, and no hidden folder."""
    out = tmp_path / "out"
    old = _old_set(out)
    _stub_reproduce(monkeypatch)
    real_replace, calls = os.replace, []

    def replace(src, dst):
        real_replace(src, dst)
        if "out" in (Path(src).name, Path(dst).name):  # a rename of the swap (not of a file in it)
            calls.append((Path(src).name, Path(dst).name))
            if len(calls) == after:
                raise KeyboardInterrupt

    monkeypatch.setattr(outputs.os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce(out)
    kept = {p.name: p.read_text() for p in out.iterdir()}
    if after == 1:
        assert kept == old
    else:
        assert sorted(kept) == ["fig01_new.png", "fig02_new.png", "fig03_new.png", "summary.json"]
    assert calls[0][0] == "out" and calls[-1][1] == "out"  # the window was entered (and the old set put back)
    assert _names(tmp_path) == ["out"]


def test_a_failure_between_outputs_leaves_none_of_the_new_ones(monkeypatch, capsys, tmp_path):
    """A full disk at the CSV of ``sweep``, after its JSON is complete: neither new file appears
    (the old JSON stays as it was), and the message names the user's CSV path."""
    records = [dict(SWEEP_RECORD)]
    chunk = types.SimpleNamespace(records=lambda simulate_jumps: records)
    replace_everywhere(monkeypatch, "wingrock_jax.wingrock._sweep", "sweep_chunks", lambda *a, **k: [chunk])
    json_path, csv_path = tmp_path / "s.json", tmp_path / "s.csv"
    json_path.write_text("old")

    def open_full_for_csv(path, mode="r", **kw):
        fh = open(path, mode, **kw)
        return fh if ".s.csv." not in str(path) else fakes._FullFile(fh, 10)

    monkeypatch.setattr(outputs, "open", open_full_for_csv, raising=False)
    assert main(["sweep", "--omega", "4.8", "--json", str(json_path), "--csv", str(csv_path)]) == 1
    assert capsys.readouterr().err.strip() == f"wingrock sweep: error: {csv_path}: No space left on device"
    assert _names(tmp_path) == ["s.json"] and json_path.read_text() == "old"


def test_a_full_disk_in_reproduce_names_the_users_path(monkeypatch, capsys, tmp_path):
    out = tmp_path / "out"
    _stub_reproduce(monkeypatch)
    fill_disk(monkeypatch, room=5)
    assert main(["reproduce", "--out", str(out)]) == 1
    assert (
        capsys.readouterr().err.strip() == f"wingrock reproduce: error: {out / 'summary.json'}: No space left on device"
    )
    assert _names(tmp_path) == []


def test_a_symlink_is_written_through(monkeypatch, capsys, tmp_path):
    """``hopf --json link.json``: the link stays a link; the file it points to (in another
    folder) gets the new content, atomically there (no temporary left in either folder)."""
    _stub_hopf(monkeypatch)
    (tmp_path / "data").mkdir()
    real = tmp_path / "data" / "r.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert main(["hopf", "--json", str(link)]) == 0
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert json.loads(real.read_text())["alpha_deg"] == pytest.approx(13.461465877)
    assert _names(tmp_path) == ["data", "link.json"] and _names(tmp_path / "data") == ["r.json"]


def test_a_fifo_gets_the_whole_json(monkeypatch, capsys, tmp_path):
    """``hopf --json pipe.json`` with pipe.json a FIFO: written into, not renamed over; the
    reader gets the whole record."""
    _stub_hopf(monkeypatch)
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    got = {}
    reader = threading.Thread(target=lambda: got.update(text=fifo.read_text()), daemon=True)
    reader.start()
    assert main(["hopf", "--json", str(fifo)]) == 0
    reader.join(30)
    assert json.loads(got["text"])["alpha_deg"] == pytest.approx(13.461465877)
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and _names(tmp_path) == ["pipe.json"]


def test_a_character_device_is_written_directly(monkeypatch, capsys):
    """``--json /dev/null`` (a character device, which a rename would replace, as root) and
    ``/dev/stdout``: written in place, the device kept."""
    _stub_hopf(monkeypatch)
    assert main(["hopf", "--json", "/dev/null"]) == 0
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert outputs.is_direct("/dev/stdout") and outputs.is_direct("/dev/null")
    assert not outputs.is_direct("/proc/x.json")  # absent: the folder check refuses it


def test_a_real_sigint_inside_the_swap_waits_for_its_end(monkeypatch, tmp_path):
    """A real SIGINT sent between the two renames of the swap (in the main thread, as from the
    Python API) is held until the swap is done: the new set is in place, then Ctrl-C is raised."""
    out = tmp_path / "out"
    _old_set(out)
    _stub_reproduce(monkeypatch)
    real_replace = os.replace

    def replace(src, dst):
        real_replace(src, dst)
        if Path(src).name == "out":  # the old set just moved aside
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(outputs.os, "replace", replace)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # also when the suite ignores it
    try:
        with pytest.raises(KeyboardInterrupt):
            rp.reproduce(out)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert _names(out) == ["fig01_new.png", "fig02_new.png", "fig03_new.png", "summary.json"]
    assert _names(tmp_path) == ["out"]
