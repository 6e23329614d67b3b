"""Artifact writer: builds the root attributes, hashes the content and writes atomically."""

from __future__ import annotations

import fcntl
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from runtime.artifact import (FORMAT, FORMAT_VERSION, HASH_ATTR, SIGNATURE_ATTR, Group, content_hash,
                              normalize, signature)
from synth import __version__

#: The suffix of the temporary file an artifact is written to before its rename.
TEMPORARY_SUFFIX = ".tmp"


def new_root(kind: str, name: str, spec_sha256: str, verified: bool) -> Group:
    """The root group with the attributes every artifact carries (no wall-clock time)."""
    return Group(attrs={"format": FORMAT, "format_version": FORMAT_VERSION, "kind": kind,
                        "name": name, "synth_version": __version__, "spec_sha256": spec_sha256,
                        "verified": bool(verified)})


def write_artifact(path: str | Path, root: Group, sign_key: bytes | None = None) -> str:
    """Hash ``root`` (and with ``sign_key`` sign it), write it to a temporary file beside
    ``path`` and rename it into place.

    A crash or an error never leaves a partial file under the final name.  Returns the
    content hash.
    """
    path = Path(path)
    root.attrs[HASH_ATTR] = content_hash(root)
    sign(root, sign_key)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=False, locking=False) as handle:   # atomic_path locks it
            _write_group(handle, root)
    return root.attrs[HASH_ATTR]


def sign(root: Group, key: bytes | None) -> None:
    """Set (``key`` given) or drop (None) the root's HMAC-SHA256 over its content hash."""
    root.attrs.pop(SIGNATURE_ATTR, None)
    if key is not None:
        root.attrs[SIGNATURE_ATTR] = signature(key, root.attrs[HASH_ATTR])


@contextmanager
def atomic_path(path: Path):
    """A temporary path beside ``path``, renamed onto it when the block succeeds, removed if not.

    The temporary file is locked while it is written, so that :func:`remove_stale_temporaries`
    of a later build can tell it from the leftover of a killed one.  The file is fsynced before
    the rename and the folder after it, so a power loss leaves the old artifact or the new one.
    The file gets the permissions a plain ``open`` would give (mkstemp's are owner-only).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX, dir=path.parent)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.fsync(fd)
        os.replace(tmp, path)
        _fsync_folder(path.parent)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        os.close(fd)


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Remove the temporary files (``.NAME.*.tmp``) that killed builds left in ``folder``: those
    no live build holds locked.  Returns the paths removed."""
    removed = []
    for tmp in folder.glob(f".*{TEMPORARY_SUFFIX}"):
        try:
            fd = os.open(tmp, os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:             # gone meanwhile, a symbolic link, or not ours to read
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            tmp.unlink()
            removed.append(tmp)
        except OSError:             # locked: a build is writing it
            pass
        finally:
            os.close(fd)
    return removed


def _fsync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_group(handle, group: Group) -> None:
    for name, value in group.attrs.items():
        value = normalize(value)
        handle.attrs[name] = list(value) if isinstance(value, tuple) else value
    for name, child in group.items.items():
        if isinstance(child, Group):
            _write_group(handle.create_group(name), child)
            continue
        value = normalize(child)
        if isinstance(value, (str, tuple)):
            handle.create_dataset(name, data=value if isinstance(value, str) else list(value),
                                  dtype=h5py.string_dtype("utf-8"))
        else:
            handle.create_dataset(name, data=np.asarray(value))
