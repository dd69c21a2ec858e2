"""A full disk, simulated: files opened by :mod:`wingrock_jax.outputs` accept ``room`` bytes (or
characters) and then fail with ``OSError(ENOSPC)``, as a real full disk does part-way through."""

import errno

from wingrock_jax import outputs


class _FullFile:
    def __init__(self, fh, room: int):
        self._fh, self._room = fh, room

    def write(self, data):
        n = min(len(data), self._room)
        self._fh.write(data[:n])
        self._room -= n
        if n < len(data):
            raise OSError(errno.ENOSPC, "No space left on device")
        return n

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._fh.__exit__(*exc)


def fill_disk(monkeypatch, room: int = 100) -> None:
    """From now on (until ``monkeypatch`` undoes it) every file written by ``outputs`` fills up."""

    def full_open(path, mode="r", **kw):
        return _FullFile(open(path, mode, **kw), room)

    monkeypatch.setattr(outputs, "open", full_open, raising=False)
