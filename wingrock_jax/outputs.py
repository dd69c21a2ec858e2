"""Output files: checked before any computing, written atomically.

Every file the commands, ``reproduce``, ``Branch.save`` / ``to_csv`` and the program store write
(JSON, CSV, figures, stored programs) goes through :func:`atomic_file`: the data go to a temporary name in the target's folder, which is renamed
over the target only once it is complete, so the target holds the old file or the new one,
never half of one; on any failure (a full disk, Ctrl-C) the temporary file is removed. A write
that fails raises :class:`OSError` naming the target.

:func:`check_output` is what the commands call on each ``--json`` / ``--csv`` / ``--plot`` /
``--out`` before they compute: a one-line ``ValueError`` (exit code 2 in the CLI) when the
folder is missing or not writable, the path is a directory, or the format is unknown.

Pure Python, no JAX: importing it is cheap. Matplotlib is imported only to list the figure
formats it can write, when a figure path is checked.
"""

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

STDOUT = "-"


def figure_formats() -> tuple[str, ...]:
    """The file suffixes (without the dot) matplotlib can write, e.g. png, pdf, svg."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def check_output(option: str, path, kind: str | None = None, *, allow_stdout: bool = False) -> None:
    """Refuse an output path that cannot be written, before any computing.

    **Arguments:**
    - ``option``: the option's name for the message, e.g. ``"--json"``.
    - ``path``: the file to be written (``"-"``, standard output, where ``allow_stdout``).
    - ``kind``: ``"figure"`` (the suffix must be a format matplotlib writes), ``"json"``, ``"csv"``
      (any suffix accepted), ``"dir"`` (a folder to be created or replaced) or None.

    Raises a one-line ``ValueError`` naming the option and the reason: the folder does not exist
    or is not writable (tried by creating and removing a temporary file in it), the path is a
    directory (for files) or a file (for ``"dir"``), or the figure format is unknown.
    """
    if allow_stdout and str(path) == STDOUT:
        return
    path = Path(path)
    if kind == "dir":
        if path.exists() and not path.is_dir():
            raise ValueError(f"{option} must be a folder, but {str(path)!r} is a file")
    elif path.is_dir():
        raise ValueError(f"{option} must be a file name, but {str(path)!r} is a directory")
    if kind == "figure":
        fmt = path.suffix.lstrip(".").lower()
        formats = figure_formats()
        if fmt not in formats:
            raise ValueError(
                f"{option} format must be one of {', '.join(formats)} (from the suffix), got {str(path)!r}"
            )
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{option} folder {str(folder)!r} does not exist (or is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"{option} folder {str(folder)!r} is not writable ({err.strerror})") from None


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


@contextlib.contextmanager
def atomic_file(path, mode: str = "w", **open_kw):
    """Open a temporary file beside ``path`` for writing; rename it to ``path`` on success.

    On any exception inside the block (also ``KeyboardInterrupt``) the temporary file is removed
    and ``path`` is left as it was. An ``OSError`` (a full disk, a vanished folder) is raised again
    as ``OSError(errno, strerror, path)``, naming the target.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with open(tmp, mode, **open_kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except OSError as err:
        _remove(tmp)
        raise OSError(err.errno, err.strerror or str(err), str(path)) from None
    except BaseException:
        _remove(tmp)
        raise


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # read once: os.umask is process-wide, not safe to toggle from threads


def _remove(tmp) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)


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
    replaces ``target`` as a whole (by two renames), so that ``target`` holds the complete old set or
    the complete new one. On any exception (also ``KeyboardInterrupt``) the temporary folder is
    removed and ``target`` is left as it was; a failed rename raises ``OSError`` naming ``target``.
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.", suffix=".tmp"))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_UMASK)
        _swap_in(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _swap_in(new: Path, target: Path) -> None:
    """Rename folder ``new`` to ``target``, moving an existing ``target`` aside first and removing
    it after; if the second rename fails the old ``target`` is put back."""
    old = None
    try:
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=new.parent, prefix=f".{target.name}.", suffix=".old"))
            os.replace(target, old)
        try:
            os.replace(new, target)
        except BaseException:
            if old is not None:
                os.replace(old, target)
                old = None
            raise
    except OSError as err:
        raise OSError(err.errno, err.strerror or str(err), str(target)) from None
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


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
