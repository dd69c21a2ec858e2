"""A self-healing store of entries on disk: exported JAX programs and small arrays.

Each entry is one file: a first line naming the format, a JSON header line with the entry's
key, the format version, the payload's size and its SHA-256 checksum, then the payload. An entry
is used only when all of these match what the caller expects; one that cannot be read, fails
its checksum, carries another key (a file copied or swapped under this name), or holds a program
whose input shapes differ is dropped with one warning line on stderr and rebuilt. Entries are
written atomically (:func:`wingrock_jax.outputs.write_bytes`); a store that cannot be written (a
full disk) costs a warning, never the computation.

Programs are stored with ``jax.export``'s own serialisation (``Exported.serialize`` /
``jax.export.deserialize``; needs the ``flatbuffers`` package), never pickle: the output pytree
(dicts, lists, tuples of arrays, and equinox Modules registered with :func:`exportable`) is
part of the serialised program. Inputs are flat arrays, so the caller flattens custom pytrees
(equinox Modules) before the call.
"""

import functools
import hashlib
import json
import logging
import re
from collections.abc import Callable
from pathlib import Path

from .outputs import write_bytes

FORMAT_VERSION = 1
MAGIC = b"wingrock-jax store entry\n"
logger = logging.getLogger(__name__)
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")  # object addresses in reprs: different in every process
_CALLS: dict = {}  # (store, name, key) -> the program, once per process


class BadEntry(Exception):
    """A stored entry that must not be used; the message says why."""


def write_entry(file: Path, key: str, payload: bytes) -> None:
    """Store ``payload`` under ``key`` in ``file`` (atomically), with its header and checksum."""
    header = {"format": FORMAT_VERSION, "key": key, "size": len(payload), "sha256": hashlib.sha256(payload).hexdigest()}
    write_bytes(file, MAGIC + json.dumps(header).encode() + b"\n" + bytes(payload))


def read_entry(file: Path, key: str) -> bytes | None:
    """The payload stored in ``file`` under ``key``, None when there is no such file.

    Raises :class:`BadEntry` when the file cannot be read, is not an entry of this format and
    version, carries another key, or its payload is truncated or fails the checksum."""
    try:
        data = Path(file).read_bytes()
    except FileNotFoundError:
        return None
    except OSError as err:
        raise BadEntry(f"unreadable: {err.strerror}") from None
    if not data.startswith(MAGIC):
        raise BadEntry("not a store entry (an older format, or damaged)")
    line, sep, payload = data[len(MAGIC) :].partition(b"\n")
    try:
        header = json.loads(line)
        version, stored_key, size, checksum = header["format"], header["key"], header["size"], header["sha256"]
    except (ValueError, KeyError, TypeError):
        raise BadEntry("damaged header") from None
    if not sep or version != FORMAT_VERSION:
        raise BadEntry(f"format version {version!r}, expected {FORMAT_VERSION}")
    if stored_key != key:
        raise BadEntry(f"holds the entry {stored_key!r}, not {key!r}")
    if len(payload) != size:
        raise BadEntry(f"truncated: {len(payload)} of {size} bytes")
    if hashlib.sha256(payload).hexdigest() != checksum:
        raise BadEntry("checksum mismatch")
    return payload


def drop(file: Path, reason: str) -> None:
    """Remove a bad entry, with one warning line naming it and why."""
    logger.warning("wingrock-jax: dropped stored entry %s (%s); rebuilding it", Path(file).name, reason)
    try:
        Path(file).unlink()
    except OSError:
        pass


def load_checked(file: Path, key: str, decode: Callable[[bytes], object]):
    """``decode(payload)`` of the entry ``file`` under ``key``, or None when it is absent or bad
    (then dropped: :func:`drop`). ``decode`` raises :class:`BadEntry` (or ``ValueError``,
    ``KeyError``, ``OSError``) for a payload whose content is unusable."""
    try:
        payload = read_entry(file, key)
        return None if payload is None else decode(payload)
    except (BadEntry, ValueError, KeyError, OSError) as err:
        drop(file, str(err))
        return None


def store_entry(file: Path, key: str, payload: bytes) -> None:
    """:func:`write_entry`, with a warning instead of an error when the store cannot be written."""
    try:
        write_entry(file, key, payload)
    except OSError as err:
        logger.warning("wingrock-jax: could not store %s (%s); continuing without it", Path(file).name, err.strerror)


def exportable(cls):
    """Register the equinox Module class ``cls`` (array fields only, no static ones) for
    ``jax.export``'s serialisation of output trees, under its module and class name; returns
    ``cls``. A program may then return ``cls`` instances, and a stored program rebuilds them."""
    import jax

    jax.export.register_pytree_node_serialization(
        cls,
        serialized_name=f"{cls.__module__}.{cls.__qualname__}",
        serialize_auxdata=lambda aux: b"",
        deserialize_auxdata=lambda data: None,
        from_children=lambda aux, children: cls(*children),
    )
    return cls


def stored_program(store: Path | None, name: str, key: str, fn: Callable, specs) -> Callable:
    """``fn`` (flat array arguments, any pytree of standard containers out) as a callable
    program, loaded from ``store`` when an entry for ``key`` is there and matches, else exported
    (``jax.export``) at ``specs`` and stored. Without a store, or when JAX cannot export ``fn``,
    it is ``jax.jit(fn)``.

    **Arguments:**
    - ``store``: the folder, or None (no store).
    - ``name``: file-name prefix for the entry (``<name>-<key>.jxp``).
    - ``key``: everything the program depends on, hashed (the caller's job).
    - ``fn``: the traceable function of flat arrays.
    - ``specs``: a ``jax.ShapeDtypeStruct`` per argument (with shardings where wanted).
    """
    import jax

    if store is None:
        return jax.jit(fn)
    file = Path(store) / f"{name}-{key}.jxp"
    expected = [(tuple(s.shape), str(s.dtype)) for s in specs]

    def decode(payload: bytes):
        try:
            exported = jax.export.deserialize(bytearray(payload))
        except Exception as err:  # noqa: BLE001  (any failure to rebuild the program: drop it)
            raise BadEntry(f"cannot deserialize: {type(err).__name__}") from None
        got = [(tuple(a.shape), str(a.dtype)) for a in exported.in_avals]
        if got != expected:
            raise BadEntry(f"input shapes {got} differ from {expected}")
        return exported

    exported = load_checked(file, key, decode)
    if exported is not None:
        return exported.call
    try:
        exported = jax.export.export(jax.jit(fn))(*specs)
        payload = exported.serialize()
    except Exception as err:  # noqa: BLE001  (a program JAX cannot export or serialise: run it traced)
        logger.warning(
            "wingrock-jax: program %s not stored (%s); tracing it in every process", name, type(err).__name__
        )
        return jax.jit(fn)
    store_entry(file, key, payload)
    return exported.call


def store_dir() -> Path | None:
    """Folder for stored programs and small entries: ``wingrock-programs`` inside JAX's
    compilation cache (None when the cache is off, also when it was turned off as not writable).
    Processes sharing it read and write whole entries (they are written atomically)."""
    import jax

    root = jax.config.jax_compilation_cache_dir
    if not root or not jax.config.jax_enable_compilation_cache:
        return None
    path = Path(root) / "wingrock-programs"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path


@functools.cache
def package_digest() -> str:
    """Hash of JAX's version, the backend and every source file of this package: a stored
    program of the generic core is rebuilt after any change to the code."""
    import jax

    digest = hashlib.sha256(f"{jax.__version__} {jax.default_backend()}".encode())
    root = Path(__file__).resolve().parent
    for file in sorted(root.rglob("*.py")):
        digest.update(str(file.relative_to(root)).encode() + file.read_bytes())
    return digest.hexdigest()[:24]


def keyed_call(name: str, key: str | None, fn: Callable, args: tuple):
    """``fn(*args)``: the stored program of :func:`stored_call` under a code ``key`` (the
    fingerprint is the key and :func:`package_digest`), or, with ``key`` None, ``fn`` under
    ``equinox.filter_jit``, traced in this process (once per function: the wrapper is kept).

    **Arguments:**
    - ``name``: file-name prefix of the entry.
    - ``key``: a string naming the code of the functions among ``args`` that the package's
      digest does not cover (a user's field: the hash of its file), or None.
    - ``fn``: traceable.
    - ``args``: a tuple, as :func:`stored_call` takes it.

    **Returns:** ``fn(*args)``'s output tree.
    """
    if key is None:
        return _jitted(fn)(*args)
    return stored_call(name, f"{key} {package_digest()}", fn, args)


@functools.cache
def _jitted(fn: Callable):
    import equinox as eqx

    return eqx.filter_jit(fn)


def stored_call(name: str, fingerprint: str, fn: Callable, args: tuple, store: Path | None = None, place=None):
    """``fn(*args)`` run by the stored program of ``fn`` (:func:`stored_program`) for these
    arguments; the program is looked up once per process. As with ``equinox.filter_jit``, the
    array leaves of ``args`` are the program's inputs and everything else (Python numbers and
    strings, functions, Modules' static fields) is static: part of the key.

    **Arguments:**
    - ``name``: file-name prefix of the entry.
    - ``fingerprint``: everything ``fn`` and the static parts of ``args`` depend on that their
      descriptions do not show (the code of the functions among them: the caller vouches, a
      different computation must give a different fingerprint).
    - ``fn``: traceable.
    - ``args``: a tuple, a pytree of arrays, Modules and static values. The static part enters
      the key by its description (``repr``, object addresses removed), the arrays by shape and dtype.
    - ``store``: the folder; None for :func:`store_dir`.
    - ``place``: a function putting the flat list of array leaves on a device, or None.

    **Returns:** ``fn(*args)``'s output tree.
    """
    import equinox as eqx
    import jax
    import numpy as np

    store = store_dir() if store is None else store
    dynamic, static = eqx.partition(args, eqx.is_array)
    leaves, in_tree = jax.tree.flatten(dynamic)
    avals = tuple((np.shape(x), np.asarray(x).dtype.str) for x in leaves)
    described = _ADDRESS.sub("", repr((in_tree, jax.tree.flatten(static))))
    key = hashlib.sha256(repr((fingerprint, described, avals)).encode()).hexdigest()[:32]
    call = _CALLS.get((store, name, key))
    if call is None:

        def flat(*flat_leaves):
            return fn(*eqx.combine(jax.tree.unflatten(in_tree, flat_leaves), static))

        specs = [jax.ShapeDtypeStruct(shape, np.dtype(dtype)) for shape, dtype in avals]
        call = _CALLS[(store, name, key)] = stored_program(store, name, key, flat, specs)
    return call(*(leaves if place is None else place(leaves)))
