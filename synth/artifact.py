"""Artifact writer: builds the root attributes, hashes the content and writes atomically."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

from runtime.artifact import (FORMAT, FORMAT_VERSION, HASH_ATTR, SIGNATURE_ATTR, Group, content_hash,
                              normalize, signature)
from synth import __version__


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
        with h5py.File(tmp, "w", track_order=False) as handle:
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

    The file gets the permissions a plain ``open`` would give (mkstemp's are owner-only).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
