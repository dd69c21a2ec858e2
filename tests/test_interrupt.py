"""Ctrl-C during any command: one line "interrupted", exit code 130, no traceback, no
half-written file; SIGTERM likewise, "terminated" and 143. Solver errors escaping a command
(equinox, XLA, a SolverError): one line, exit code 1. Computations are stubbed, but for one:
real signals go to fresh processes blocked inside a stubbed command, and one SIGINT to a cold
``sweep`` while it compiles."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from wingrock_jax import outputs
from wingrock_jax.cli import main

from .fakes import FROM_A_TERMINAL, child_env, replace_everywhere, wingrock_child

ROOT = Path(__file__).resolve().parent.parent


def _raise(error):
    def stub(*args, **kwargs):
        raise error

    return stub


@pytest.mark.parametrize(
    "argv, module, name",
    [
        (["hopf"], "wingrock_jax.wingrock.branch_program", "wing_rock_hopf_record"),
        (["branch"], "wingrock_jax.wingrock.branch_program", "wing_rock_branch"),
        (["sweep", "--omega", "4.8"], "wingrock_jax.wingrock._sweep", "sweep_chunks"),
        (["tune", "--omega-start", "4.8"], "wingrock_jax.wingrock.tuning", "tune"),
        (["orbit", "--alpha", "14.3"], "wingrock_jax.commands.orbit", "orbit_record"),
        (["reproduce"], "wingrock_jax.wingrock._reproduce", "compute"),
    ],
)
def test_ctrl_c_in_any_command(monkeypatch, capsys, tmp_path, argv, module, name):
    monkeypatch.chdir(tmp_path)
    replace_everywhere(monkeypatch, module, name, _raise(KeyboardInterrupt()))
    assert main(argv) == 130
    assert capsys.readouterr().err == f"wingrock {argv[0]}: interrupted\n"
    assert list(tmp_path.iterdir()) == []  # reproduce's default folder is not even created


def test_ctrl_c_while_writing_leaves_no_file(monkeypatch, capsys, tmp_path):

    from wingrock_jax.wingrock.records import hopf_record_from_values

    record = hopf_record_from_values(13.46, 2.313, -0.1)
    replace_everywhere(
        monkeypatch, "wingrock_jax.wingrock.branch_program", "wing_rock_hopf_record", lambda *a, **k: record
    )
    real_open = open

    class Interrupted:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            self.fh.write(data[:10])
            raise KeyboardInterrupt

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.fh.__exit__(*exc)

    monkeypatch.setattr(outputs, "open", lambda *a, **k: Interrupted(real_open(*a, **k)), raising=False)
    assert main(["hopf", "--json", str(tmp_path / "h.json")]) == 130
    assert capsys.readouterr().err == "wingrock hopf: interrupted\n"
    assert list(tmp_path.iterdir()) == []


def _equinox_error():
    import equinox as eqx
    import jax.numpy as jnp

    try:
        eqx.error_if(jnp.ones(2), jnp.asarray(True), "The maximum number of solver steps was reached.")
    except eqx.EquinoxRuntimeError as err:
        return err
    pytest.fail("equinox raised nothing")


def test_solver_errors_become_one_line(monkeypatch, capsys):
    error = _equinox_error()
    assert "\n" in str(error)  # equinox's own message is many lines
    replace_everywhere(monkeypatch, "wingrock_jax.commands.orbit", "orbit_record", _raise(error))
    assert main(["orbit", "--alpha", "14.3"]) == 1
    err = capsys.readouterr().err
    assert err == "wingrock orbit: solver failed: The maximum number of solver steps was reached.\n"


def test_xla_runtime_errors_become_one_line(monkeypatch, capsys):
    import jax

    replace_everywhere(
        monkeypatch,
        "wingrock_jax.wingrock.branch_program",
        "wing_rock_hopf_record",
        _raise(jax.errors.JaxRuntimeError("INTERNAL: Failed to deserialize StableHLO\nmore")),
    )
    assert main(["hopf"]) == 1
    assert capsys.readouterr().err == "wingrock hopf: solver failed: INTERNAL: Failed to deserialize StableHLO\n"


def test_a_solve_that_does_not_converge_is_exit_1(monkeypatch, capsys):
    from wingrock_jax.errors import SolverError

    error = SolverError("no small cycle converged near the Hopf point (model augmented, omega 4.8)")
    replace_everywhere(monkeypatch, "wingrock_jax.wingrock.branch_program", "wing_rock_branch", _raise(error))
    assert main(["branch"]) == 1
    assert capsys.readouterr().err == f"wingrock branch: solver failed: {error}\n"


def test_other_bugs_still_show_their_traceback(monkeypatch):
    replace_everywhere(
        monkeypatch, "wingrock_jax.wingrock.branch_program", "wing_rock_hopf_record", _raise(ZeroDivisionError("bug"))
    )
    with pytest.raises(ZeroDivisionError):
        main(["hopf"])


SCRIPT = textwrap.dedent(
    """
    import signal, sys, time
    # as from a terminal: a suite started in the background (``pytest ... &``) hands its children
    # SIGINT ignored, as POSIX shells do for background jobs, and then Ctrl-C could not be tested
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from wingrock_jax import outputs
    import wingrock_jax.wingrock.branch_program as program
    from wingrock_jax.cli import main

    def blocked(*args, **kwargs):
        with outputs.atomic_file(sys.argv[1]) as fh:  # a file half-written when Ctrl-C comes
            fh.write("{\\"half\\": ")
            print("ready", flush=True)
            for _ in range(1200):  # short sleeps: a SIGINT taken by one of JAX's threads is
                time.sleep(0.05)   # handled at the next bytecode, not after one long sleep

    program.wing_rock_hopf_record = blocked
    sys.exit(main(["hopf", "--json", sys.argv[1]]))
    """
)


@pytest.mark.slow
def test_sigint_to_a_running_command(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    target = tmp_path / "h.json"
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(target)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    assert err == "wingrock hopf: interrupted\n"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_ctrl_c_while_xla_compiles(tmp_path):
    """SIGINT 15 s into a cold ``sweep`` of 32 members (no cache: every program compiles, which
    takes far longer): the command's thread is inside tracing or an XLA compilation, the main
    thread answers. Exit 130 within 2 s, the one line, no file. The compile is not waited for."""
    argv = ["sweep", "--omega", "4.2:5.2:32", "--json", "s.json", "--csv", "s.csv", "--plot", "s.png"]
    proc = subprocess.Popen(
        wingrock_child(*argv),
        cwd=tmp_path,
        env=child_env(WINGROCK_JAX_CACHE="off"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(15)
        assert proc.poll() is None, proc.communicate()  # still computing: the test means something
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        took = time.perf_counter() - sent
    finally:
        proc.kill()
    assert proc.returncode == 130 and took < 2.0, (proc.returncode, took, err)
    assert err.strip().splitlines()[-1] == "wingrock sweep: interrupted"
    assert list(tmp_path.iterdir()) == []


TERM_SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    import wingrock_jax.wingrock._reproduce as rp
    from wingrock_jax.cli import main

    def write_figures(res, out, fmt):  # stopped inside the staging folder, one figure drawn
        (Path(out) / f"fig01_new.{fmt}").write_text("new")
        print("ready", flush=True)
        time.sleep(600)

    rp.compute = lambda console, chunk_size: None
    rp.write_figures = write_figures
    sys.exit(main(["reproduce", "--out", sys.argv[1]]))
    """
)


@pytest.mark.slow
def test_sigterm_while_reproduce_draws(tmp_path):
    """SIGTERM to ``reproduce`` while it draws into its hidden staging folder (the computation
    stubbed, the signal real): exit 143, one line "terminated", the old set whole and no hidden
    folder left beside it."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("old")
    proc = subprocess.Popen(
        [sys.executable, "-c", FROM_A_TERMINAL + TERM_SCRIPT, str(out)],
        env=child_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "ready"
        assert len(list(tmp_path.iterdir())) == 2  # out and its staging folder
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143
    assert err.strip().splitlines()[-1] == "wingrock reproduce: terminated"
    assert [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "summary.json").read_text() == "old"
