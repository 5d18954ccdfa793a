"""Checkpoints: a run's complete state in one file, written atomically, read back to continue the run bit for bit.

A checkpoint is an uncompressed NumPy ``.npz`` archive (a zip file: every member carries a CRC-32 that is checked
on reading, so a corrupt or truncated file is refused) holding

* ``meta``: one JSON document — the format, the wsph version that wrote it, the scene's name and parameters, the
  run's options, the time [s], the step, the frames written and what the solver needs to go on as it was (the
  smoothing lengths that size its grid, the first time step, its Verlet lists' bookkeeping);
* ``state/NAME``: every per-particle array of the state as it stands (positions [m], velocities [m/s], densities,
  the rates of the last step, ids, ... — :data:`wsph.state.PER_PARTICLE`);
* ``bodies/NAME``: the rigid bodies' poses, velocities, accelerations, forces and torques;
* ``open/NAME``: the open boundaries' free slots, next id, mass ledger and outlet average;
* ``lists/NAME``: the Verlet neighbour lists as last recorded (their rows, in indices of the stored state), so that
  every later pair sum runs in the order it would have run;
* ``log/NAME``: the probes' readings so far.

Writing (:func:`write`) goes to ``PATH.partial``, is flushed to the disk, then the checkpoint before it is kept as
:func:`previous_path` and the new one renamed into place: a crash while writing leaves the previous checkpoint
intact. Reading (:func:`load`) refuses a file of another format, another wsph version, or one that does not read
back whole, in one line (:class:`CheckpointError`); with ``fall_back`` it then takes the previous checkpoint,
saying so.

The stepping draws no random numbers: the particles, the bodies, the open boundaries, the lists and the time are
the whole of a run's state.
"""

from __future__ import annotations

import json
import os
import warnings
import zipfile

import numpy as np

from . import __version__

__all__ = ["CheckpointError", "FORMAT", "write", "load", "read_meta", "previous_path", "checkpoint_path"]

FORMAT = 1  # the layout of the archive: a reader refuses another


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: unreadable, truncated, corrupt, of another format or wsph version, or of
    another scene or run."""


class _Unreadable(CheckpointError):
    """A checkpoint that is not there or does not read back whole (the one before it may stand in)."""


def checkpoint_path(out: str) -> str:
    """``DIR/STEM.checkpoint.npz`` for the output ``DIR/STEM.usdc``."""
    return os.path.splitext(os.fspath(out))[0] + ".checkpoint.npz"


def previous_path(path: str) -> str:
    """Where the checkpoint before ``path`` is kept: ``STEM.previous.npz`` for ``STEM.npz``."""
    base, ext = os.path.splitext(os.fspath(path))
    return f"{base}.previous{ext or '.npz'}"


def write(path, meta: dict, arrays: dict[str, np.ndarray]) -> int:
    """Write a checkpoint atomically (module docstring); returns its size [bytes].

    ``meta``: JSON-serialisable; ``format`` and ``wsph_version`` are added. ``arrays``: member name -> array.
    """
    path = os.fspath(path)
    meta = {"format": FORMAT, "wsph_version": __version__, **meta}
    partial = path + ".partial"
    members = {"meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
    members.update({name: np.ascontiguousarray(values) for name, values in arrays.items()})
    try:
        with open(partial, "wb") as f:
            np.savez(f, **members)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:  # the checkpoints before stay as they are
        if os.path.exists(partial):
            os.remove(partial)
        raise
    if os.path.exists(path):
        os.replace(path, previous_path(path))
    os.replace(partial, path)
    _sync_folder(path)
    return os.path.getsize(path)


def _sync_folder(path: str) -> None:
    """The renames on the disk too (POSIX; a folder cannot be opened for it everywhere)."""
    try:
        fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _read(path: str, arrays: bool) -> tuple[dict, dict[str, np.ndarray]]:
    """(meta, arrays) of the checkpoint at ``path`` (meta only without ``arrays``); CheckpointError naming what is
    wrong."""
    if not os.path.isfile(path):
        raise _Unreadable(f"checkpoint {path}: no such file")
    if not zipfile.is_zipfile(path):
        raise _Unreadable(f"checkpoint {path} is truncated or corrupt (not a whole .npz archive)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            meta = json.loads(archive["meta"].tobytes().decode())
            if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                found = meta.get("format") if isinstance(meta, dict) else None
                raise CheckpointError(f"checkpoint {path}: format {found!r}, this wsph reads format {FORMAT}")
            if meta.get("wsph_version") != __version__:
                raise CheckpointError(f"checkpoint {path} was written by wsph {meta.get('wsph_version')}, this is "
                                      f"wsph {__version__}: restart it with the version that wrote it")
            values = {name: archive[name] for name in archive.files if name != "meta"} if arrays else {}
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise _Unreadable(f"checkpoint {path} is truncated or corrupt ({type(exc).__name__}: {exc})") from None
    return meta, values


def read_meta(path, fall_back: bool = False) -> dict:
    """The checkpoint's ``meta`` without its arrays (CheckpointError where it cannot be used; with ``fall_back``
    the previous checkpoint's where that one can)."""
    path = os.fspath(path)
    try:
        return _read(path, arrays=False)[0]
    except _Unreadable as exc:
        if not (fall_back and os.path.isfile(previous_path(path))):
            raise
        try:
            return _read(previous_path(path), arrays=False)[0]
        except CheckpointError:
            raise exc from None


def load(path, fall_back: bool = True) -> tuple[str, dict, dict[str, np.ndarray]]:
    """(the path read, meta, arrays) of the checkpoint at ``path``; where that one is missing or does not read back
    whole and ``fall_back``, the previous one (:func:`previous_path`), with a warning that names why;
    CheckpointError where neither can be used, or where ``path`` is of another format or wsph version."""
    path = os.fspath(path)
    try:
        return (path, *_read(path, arrays=True))
    except _Unreadable as exc:
        earlier = previous_path(path)
        if not (fall_back and os.path.isfile(earlier)):
            raise
        try:
            meta, values = _read(earlier, arrays=True)
        except CheckpointError:
            raise exc from None
        warnings.warn(f"{exc}; restarting from the previous checkpoint {earlier} (t = {meta['time']:.6g} s)",
                      stacklevel=2)
        return earlier, meta, values


def as_json(value):
    """A scene parameter as JSON holds it (tuples as lists; anything else not a number, str, bool or None as its
    repr), for comparing a checkpoint's scene with another."""
    if isinstance(value, (list, tuple)):
        return [as_json(v) for v in value]
    if isinstance(value, dict):
        return {str(k): as_json(v) for k, v in value.items()}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)
