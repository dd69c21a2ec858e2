"""Every --json / --csv / --plot / --out is checked before any computing: a one-line error,
exit code 2, and nothing written. The computations are replaced by stubs that fail the test if
they are called, so nothing here compiles."""

import os
import time

import pytest

from wingrock_jax.cli import main
from wingrock_jax.outputs import check_output

from .fakes import forbid

COMPUTE = {
    "branch": ("wingrock_jax.wingrock.branch_program", "wing_rock_branch"),
    "hopf": ("wingrock_jax.wingrock.problem", "wing_rock_hopf"),
    "orbit": ("wingrock_jax.commands.orbit", "orbit_record"),
    "sweep": ("wingrock_jax.wingrock._sweep", "sweep_chunks"),
    "tune": ("wingrock_jax.wingrock.tuning", "tune"),
    "reproduce": ("wingrock_jax.wingrock._reproduce", "compute"),
}
REQUIRED = {"orbit": ["--alpha", "14.3"], "sweep": ["--omega", "4.8"], "tune": ["--omega-start", "4.8"]}


def _refused(monkeypatch, capsys, command, *options):
    forbid(monkeypatch, *COMPUTE[command])
    code = main([command, *REQUIRED.get(command, []), *options])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "\n" not in err and "Traceback" not in err and err.startswith(f"wingrock {command}: error:")
    return err


@pytest.mark.parametrize("command", ["branch", "hopf", "orbit", "sweep", "tune"])
def test_json_in_an_unwritable_folder(monkeypatch, capsys, command):
    err = _refused(monkeypatch, capsys, command, "--json", "/proc/x.json")
    assert "--json folder '/proc' is not writable" in err


@pytest.mark.parametrize("command", ["branch", "hopf", "orbit", "sweep", "tune"])
def test_json_naming_a_directory(monkeypatch, capsys, tmp_path, command):
    err = _refused(monkeypatch, capsys, command, "--json", str(tmp_path))
    assert "is a directory" in err


@pytest.mark.parametrize("command", ["branch", "sweep"])
def test_a_bad_csv_leaves_no_json_behind(monkeypatch, capsys, tmp_path, command):
    json_path = tmp_path / "o.json"
    err = _refused(monkeypatch, capsys, command, "--json", str(json_path), "--csv", "/proc/x.csv")
    assert "--csv" in err and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["branch", "sweep"])
def test_an_unknown_figure_format_is_refused_first(monkeypatch, capsys, tmp_path, command):
    err = _refused(
        monkeypatch, capsys, command, "--json", str(tmp_path / "o.json"), "--plot", str(tmp_path / "o.bogus")
    )
    assert "--plot format must be one of" in err and "png" in err and "'" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["branch", "sweep"])
def test_a_missing_folder(monkeypatch, capsys, tmp_path, command):
    err = _refused(monkeypatch, capsys, command, "--plot", str(tmp_path / "no" / "o.png"))
    assert "does not exist" in err


def test_two_options_naming_one_file(monkeypatch, capsys, tmp_path):
    same = str(tmp_path / "o.out")
    err = _refused(monkeypatch, capsys, "branch", "--json", same, "--csv", same)
    assert "--json and --csv name the same file" in err


def test_reproduce_out_is_a_file(monkeypatch, capsys, tmp_path):
    file = tmp_path / "f"
    file.write_text("keep")
    err = _refused(monkeypatch, capsys, "reproduce", "--out", str(file))
    assert "must be a folder" in err and file.read_text() == "keep"


def test_reproduce_out_in_a_missing_folder(monkeypatch, capsys, tmp_path):
    err = _refused(monkeypatch, capsys, "reproduce", "--out", str(tmp_path / "no" / "out"))
    assert "does not exist" in err and list(tmp_path.iterdir()) == []


def test_reproduce_never_replaces_a_folder_of_other_files(monkeypatch, capsys, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "summary.json").write_text("{}")
    err = _refused(monkeypatch, capsys, "reproduce", "--out", str(tmp_path))
    assert "notes.txt" in err and "new or empty folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "summary.json"]


@pytest.mark.parametrize("content", [[], ["summary.json", "fig01_root_locus.png"]], ids=["empty", "an earlier set"])
def test_reproduce_out_dot_is_refused_before_computing(monkeypatch, capsys, tmp_path, content):
    """``reproduce --out .``: the current folder cannot be renamed (nor one above it: the shell
    would be left in a removed folder), so it is refused at once, empty or holding a set."""
    for name in content:
        (tmp_path / name).write_text("old")
    monkeypatch.chdir(tmp_path)
    start = time.perf_counter()
    for out in (".", str(tmp_path), ".."):
        err = _refused(monkeypatch, capsys, "reproduce", "--out", out)
        assert "is the current folder or one above it" in err and "new or empty folder" in err
    assert time.perf_counter() - start < 2.0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(content)


def test_a_fifo_and_a_device_are_checked_as_themselves(tmp_path):
    """A FIFO or a device is written in place, so its folder need not be writable (/dev), only
    itself; a symlink is checked at its target's folder."""
    fifo = tmp_path / "p.json"
    os.mkfifo(fifo)
    check_output("--json", fifo, "json")
    check_output("--json", "/dev/null", "json")
    check_output("--json", "/dev/stdout", "json")
    link = tmp_path / "l.json"
    link.symlink_to("/proc/x.json")
    with pytest.raises(ValueError, match="--json folder '/proc' is not writable"):
        check_output("--json", link, "json")


def test_standard_output_and_plain_files_pass(tmp_path):
    check_output("--json", "-", "json", allow_stdout=True)
    check_output("--plot", tmp_path / "chart.pdf", "figure")
    check_output("--csv", tmp_path / "t.csv", "csv")
    check_output("--out", tmp_path / "new", "dir")
    assert list(tmp_path.iterdir()) == []  # the writability probe leaves nothing
