"""Output files: checked before any computing, written atomically, all of a command's or none.

Every file the commands, ``reproduce``, ``Branch.save`` / ``to_csv`` and the program store write
(JSON, CSV, figures, stored programs) goes through :func:`atomic_file`: the data go to a temporary
name in the target's folder, which is renamed over the target only once it is complete, so the
target holds the old file or the new one, never half of one; on any failure (a full disk, Ctrl-C)
the temporary file is removed. A write that fails raises :class:`OSError` naming the target.
As Unix tools do, a symlink is written through (atomically at the file it points to; the link
stays), and a FIFO, a character device or a descriptor (``/dev/stdout``, ``/dev/fd/N``) is written
directly: it cannot be renamed over.

:func:`check_output` is what the commands call on each ``--json`` / ``--csv`` / ``--plot`` /
``--out`` before they compute: a one-line ``ValueError`` (exit code 2 in the CLI) when the
folder is missing or not writable, the path is a directory, or the format is unknown. Inside
:func:`output_set` (the CLI runs each command in one) the files so checked are the command's
outputs: their renames wait until the command has written all of them, so a failure part-way
(a full disk between the JSON and the CSV) leaves none of the new ones. :func:`abandon` is the
clean-up of an interrupted command: every temporary file and folder is removed and no rename
happens after it.

Pure Python, no JAX: importing it is cheap. Matplotlib is imported only to list the figure
formats it can write, when a figure path is checked.
"""

import contextlib
import json
import math
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

STDOUT = "-"
DESCRIPTOR_FOLDERS = ("/dev/", "/proc/")  # /dev/stdout, /dev/fd/N, /proc/self/fd/N: open descriptors


def figure_formats() -> tuple[str, ...]:
    """The file suffixes (without the dot) matplotlib can write, e.g. png, pdf, svg."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def is_direct(path) -> bool:
    """Whether ``path`` is written in place rather than renamed over: it exists and is neither a
    regular file nor a folder (a FIFO, a character device, a socket), or it names an open
    descriptor (an existing path under ``/dev/`` or ``/proc/``, e.g. ``/dev/stdout`` redirected
    to a file: the shell's file is written, not replaced)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)) or os.path.abspath(path).startswith(DESCRIPTOR_FOLDERS)


def write_target(path) -> Path:
    """The file an atomic write of ``path`` replaces: ``path``, or the file its symlinks point to
    (the link is kept and its target updated, as ``cp`` and shell redirection do)."""
    path = Path(path)
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_output(option: str, path, kind: str | None = None, *, allow_stdout: bool = False) -> None:
    """Refuse an output path that cannot be written, before any computing.

    **Arguments:**
    - ``option``: the option's name for the message, e.g. ``"--json"``.
    - ``path``: the file to be written (``"-"``, standard output, where ``allow_stdout``).
    - ``kind``: ``"figure"`` (the suffix must be a format matplotlib writes), ``"json"``, ``"csv"``
      (any suffix accepted), ``"dir"`` (a folder to be created or replaced) or None.

    Raises a one-line ``ValueError`` naming the option and the reason: the folder does not exist
    or is not writable (tried by creating and removing a temporary file in it), the path is a
    directory (for files) or a file (for ``"dir"``), the figure format is unknown, or a folder
    that cannot be replaced (the current folder or one above it, a mount point). A FIFO or a
    device (:func:`is_direct`) must itself be writable; a symlink is checked at its target.
    Inside :func:`output_set` a file so checked becomes one of the command's outputs.
    """
    if allow_stdout and str(path) == STDOUT:
        return
    if kind == "dir":
        _check_replaceable(option, Path(path))
    elif Path(path).is_dir():
        raise ValueError(f"{option} must be a file name, but {str(path)!r} is a directory")
    if kind == "figure":
        fmt = Path(path).suffix.lstrip(".").lower()
        formats = figure_formats()
        if fmt not in formats:
            raise ValueError(
                f"{option} format must be one of {', '.join(formats)} (from the suffix), got {str(path)!r}"
            )
    if kind != "dir" and is_direct(path):
        if not os.access(path, os.W_OK):
            raise ValueError(f"{option} {str(path)!r} is not writable")
        return
    target = Path(path) if kind == "dir" else write_target(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{option} folder {str(folder)!r} does not exist (or is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"{option} folder {str(folder)!r} is not writable ({err.strerror})") from None
    if kind != "dir":
        _declare(path)


def _check_replaceable(option: str, path: Path) -> None:
    """A folder that :func:`staged_folder` can replace: absent, or a folder that is neither the
    current folder (nor one above it: the shell would be left in a removed folder) nor a mount
    point (a rename cannot move it)."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} must be a folder, but {str(path)!r} is a file")
    if not path.is_dir():
        return
    here, there = Path.cwd().resolve(), path.resolve()
    if there == here or there in here.parents:
        raise ValueError(
            f"{option} folder {str(path)!r} is the current folder or one above it, which cannot be replaced "
            "as a whole: choose a new or empty folder below it"
        )
    if os.path.ismount(there):
        raise ValueError(f"{option} folder {str(path)!r} is a mount point, which cannot be replaced: choose another")


def check_distinct(**paths) -> None:
    """One-line ``ValueError`` when two output options name the same file."""
    seen = {}
    for option, path in paths.items():
        if path is None or str(path) == STDOUT:
            continue
        real = os.path.realpath(path)
        if real in seen:
            raise ValueError(f"{seen[real]} and {option} name the same file {str(path)!r}")
        seen[real] = option


# The registry of what is being written, shared by every thread: the temporaries that exist (to
# be removed by `abandon`), the command's outputs waiting for their rename (`output_set`), and
# the flag that stops every rename once the command is abandoned. A rename (the moment an output
# becomes visible) and the creation of a temporary happen under the lock, so `abandon`, which
# takes it, never sees half of a swap.
_LOCK = threading.RLock()
_temporaries: set[Path] = set()
_state = {"abandoned": False, "declared": None, "pending": None}


class Abandoned(KeyboardInterrupt):
    """A write attempted after :func:`abandon`: the command was interrupted."""


def _declare(path) -> None:
    with _LOCK:
        if _state["declared"] is not None:
            _state["declared"].add(os.path.abspath(path))


def _new_temporary(make) -> Path:
    """``make()`` (a function creating a temporary file or folder, returning its path), registered."""
    with _LOCK:
        if _state["abandoned"]:
            raise Abandoned
        tmp = Path(make())
        _temporaries.add(tmp)
        return tmp


def _drop_temporary(tmp: Path) -> None:
    with _LOCK:
        _temporaries.discard(tmp)
        if tmp.is_dir() and not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)


def _commit(tmp: Path, target: Path) -> None:
    """Rename the complete temporary ``tmp`` over ``target`` (not once abandoned)."""
    with _LOCK:
        if _state["abandoned"]:
            raise Abandoned
        os.replace(tmp, target)
        _temporaries.discard(tmp)


@contextlib.contextmanager
def output_set():
    """The outputs of one command, renamed into place together when the block ends without error.

    Files checked by :func:`check_output` inside the block are written to their temporaries as
    usual, but renamed only at the end, one after the other under the lock; on any exception in
    the block every one of their temporaries is removed, and no new output appears. The renames
    write no data (a full disk fails the writes before them); should one fail all the same, those
    before it stay done. An ``OSError`` of a rename names the user's path."""
    with _LOCK:
        _state["declared"], _state["pending"] = set(), []
    try:
        yield
        with _LOCK:
            for tmp, target, path in _state["pending"]:
                try:
                    _commit(tmp, target)
                except OSError as err:
                    raise OSError(err.errno, err.strerror or str(err), str(path)) from None
    finally:
        with _LOCK:
            pending = _state["pending"]
            _state["declared"] = _state["pending"] = None
            for tmp, _, _ in pending:
                _drop_temporary(tmp)


def abandon() -> None:
    """Remove every temporary file and folder being written, and refuse every rename and new
    temporary from now on (:class:`Abandoned`): the clean-up of an interrupted command, called
    from another thread while the command's thread may still be computing. Waits for a rename
    in progress, so a folder swap is whole."""
    with _LOCK:
        _state["abandoned"] = True
        for tmp in list(_temporaries):
            _drop_temporary(tmp)


@contextlib.contextmanager
def atomic_file(path, mode: str = "w", **open_kw):
    """Open a temporary file beside ``path`` for writing; rename it to ``path`` on success.

    On any exception inside the block (also ``KeyboardInterrupt``) the temporary file is removed
    and ``path`` is left as it was. An ``OSError`` (a full disk, a vanished folder) is raised again
    as ``OSError(errno, strerror, path)``, naming the target. A symlink is written through to
    its target (:func:`write_target`); a FIFO or device is opened and written directly
    (:func:`is_direct`). Inside :func:`output_set`, a declared output is renamed when the set ends.
    """
    if is_direct(path):
        try:
            with open(path, mode, **open_kw) as fh:
                yield fh
        except OSError as err:
            raise OSError(err.errno, err.strerror or str(err), str(path)) from None
        return
    target = write_target(path)
    folder = target.parent if str(target.parent) else Path(".")

    def make():
        fd, name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
        os.close(fd)
        return name

    tmp = None
    try:
        tmp = _new_temporary(make)
        with open(tmp, mode, **open_kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        with _LOCK:
            if _state["declared"] is not None and os.path.abspath(path) in _state["declared"]:
                _state["pending"].append((tmp, target, path))
                return
        _commit(tmp, target)
    except OSError as err:
        if tmp is not None:
            _drop_temporary(tmp)
        raise OSError(err.errno, err.strerror or str(err), str(path)) from None
    except BaseException:
        if tmp is not None:
            _drop_temporary(tmp)
        raise


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # read once: os.umask is process-wide, not safe to toggle from threads


def write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_file`)."""
    with atomic_file(path, "wb") as fh:
        fh.write(data)


def write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_file`)."""
    with atomic_file(path, "w", encoding="utf-8") as fh:
        fh.write(text)


def check_replaceable_folder(option: str, path, is_output: Callable[[str], bool]) -> None:
    """One-line ``ValueError`` unless ``path`` is absent, empty, or holds only files for which
    ``is_output(name)`` holds: :func:`staged_folder` replaces the folder as a whole, so it must
    not hold anything the user would lose."""
    path = Path(path)
    if not path.is_dir():
        return
    foreign = sorted(entry.name for entry in path.iterdir() if not (entry.is_file() and is_output(entry.name)))
    if foreign:
        raise ValueError(
            f"{option} folder {str(path)!r} holds {len(foreign)} entries that are not outputs of this command "
            f"(e.g. {foreign[0]!r}), and would be replaced as a whole: choose a new or empty folder"
        )


@contextlib.contextmanager
def staged_folder(target):
    """Yield a new temporary folder beside ``target`` to write a set of files into; on success it
    replaces ``target`` as a whole (:func:`_swap_in`), so that ``target`` holds the complete old
    set or the complete new one. On any exception (also ``KeyboardInterrupt``) the temporary
    folder is removed and ``target`` is left as it was. An ``OSError``, of a file written in the
    folder or of a rename, names the path under ``target``, never the temporary folder.
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    tmp = _new_temporary(lambda: tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.", suffix=".tmp"))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_UMASK)
        _swap_in(tmp, target)
    except OSError as err:
        name = err.filename
        if name is not None and Path(name).is_relative_to(tmp):
            name = target / Path(name).relative_to(tmp)
        raise OSError(err.errno, err.strerror or str(err), str(name or target)) from None
    finally:
        _drop_temporary(tmp)


def _swap_in(new: Path, target: Path) -> None:
    """Rename folder ``new`` to ``target``, moving an existing ``target`` aside first and removing
    it only once ``new`` is in place; if the second rename fails the old ``target`` is put back.
    Under the lock (no :func:`abandon` between the renames) and, in the main thread, with
    SIGINT and SIGTERM held until the swap is done: never both sets lost."""
    with _LOCK, _signals_held():
        if _state["abandoned"]:
            raise Abandoned
        old = None
        try:
            if target.exists():
                old = Path(tempfile.mkdtemp(dir=new.parent, prefix=f".{target.name}.", suffix=".old"))
                os.replace(target, old)
            os.replace(new, target)
        except BaseException:
            if old is not None and old.exists():
                if target.exists():  # the new set is in place
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.replace(old, target)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def _signals_held():
    """In the main thread, SIGINT and SIGTERM are noted instead of handled inside the block and
    delivered again at its end; elsewhere (Python runs signal handlers only in the main thread)
    nothing to do."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted = []
    held = [sig for sig in HELD_SIGNALS if signal.getsignal(sig) is not None]  # None: a handler set outside Python
    previous = {sig: signal.signal(sig, lambda signum, frame: noted.append(signum)) for sig in held}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(noted):
            signal.raise_signal(sig)


HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def save_figure(fig, path, dpi: int = 130) -> None:
    """Save a matplotlib figure to ``path`` atomically; the format follows the suffix."""
    fmt = Path(path).suffix.lstrip(".").lower()
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)


def json_safe(record):
    """``record`` with every non-finite float replaced by None, and the list of where.

    **Returns:** ``(clean, paths)``; ``paths`` are dotted locations such as ``"hopf.lam"``
    or ``"points.3.period_s"``.
    """
    replaced = []

    def clean(value, where):
        if isinstance(value, float) and not math.isfinite(value):
            replaced.append(where)
            return None
        if isinstance(value, dict):
            return {k: clean(v, f"{where}.{k}" if where else str(k)) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v, f"{where}.{i}" if where else str(i)) for i, v in enumerate(value)]
        return value

    return clean(record, ""), replaced


def json_text(record: dict) -> str:
    """Strict JSON of ``record``: a non-finite number (a failed quantity) is written as null, and
    the record gains ``"non_finite": [locations]`` saying which values failed."""
    clean, replaced = json_safe(record)
    if replaced and isinstance(clean, dict):
        clean["non_finite"] = replaced
    return json.dumps(clean, indent=2, allow_nan=False) + "\n"
