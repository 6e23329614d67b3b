"""Artifact writer: builds the root attributes, hashes the content and writes atomically."""

from __future__ import annotations

import fcntl
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np
from h5py import h5a, h5d, h5g, h5p, h5s, h5t

from runtime.artifact import (FORMAT, FORMAT_VERSION, HASH_ATTR, SIGNATURE_ATTR, Group, content_hash,
                              normalize, signature)
from synth import __version__

#: The suffix of the temporary file an artifact is written to before its rename.
TEMPORARY_SUFFIX = ".tmp"
#: The dtype every string is written with.
STRING = h5py.string_dtype("utf-8")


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
    """Write ``group``'s attributes and children into the open h5py group or file ``handle``.

    The file is the one h5py's high-level calls (``attrs[name] = value``, ``create_group``,
    ``create_dataset(name, data=...)``) would write, made with its low-level calls: the
    property lists once per file, a datatype once per dtype, each value written as it is
    created."""
    _write_objects(handle.id, group, _Creation())


class _Creation:
    """The property lists and datatypes h5py's high-level calls would make, made once."""

    def __init__(self):
        self._links = {}                # h5py's default_lcpl, its name encoding set per name
        for charset in (h5t.CSET_ASCII, h5t.CSET_UTF8):
            self._links[charset] = h5p.create(h5p.LINK_CREATE)
            self._links[charset].set_create_intermediate_group(True)
            self._links[charset].set_char_encoding(charset)
        self.group_plist = h5p.create(h5p.GROUP_CREATE)
        self.group_plist.set_obj_track_times(False)
        self.dataset_plist = h5p.create(h5p.DATASET_CREATE)
        self.dataset_plist.set_obj_track_times(False)
        self.dataset_plist.set_attr_creation_order(0)
        self._types: dict = {}
        self._spaces: dict = {}

    def group_links(self, name: str):
        """The link creation property list h5py gives a group named ``name``."""
        return self._links[h5t.CSET_ASCII if name.isascii() else h5t.CSET_UTF8]

    def types(self, dtype: np.dtype):
        """The file (logical) and memory datatypes of ``dtype``, one of :func:`_data`'s (whose
        only object dtype is :data:`STRING`)."""
        if dtype.str not in self._types:
            self._types[dtype.str] = (h5t.py_create(dtype, logical=True), h5t.py_create(dtype))
        return self._types[dtype.str]

    def space(self, shape: tuple):
        """The simple dataspace of ``shape`` (HDF5 copies it into each object)."""
        if shape not in self._spaces:
            self._spaces[shape] = h5s.create_simple(shape)
        return self._spaces[shape]


def _write_objects(oid, group: Group, creation: _Creation) -> None:
    """Write ``group`` into the low-level group ``oid``: attributes, then children in order."""
    for name, value in group.attrs.items():
        data = _data(normalize(value))
        file_type, memory_type = creation.types(data.dtype)
        attr = h5a.create(oid, name.encode("utf-8"), file_type, creation.space(data.shape))
        attr.write(data, mtype=memory_type)
        attr.close()
    for name, child in group.items.items():
        if isinstance(child, Group):
            sub = h5g.create(oid, name.encode("utf-8"), lcpl=creation.group_links(name),
                             gcpl=creation.group_plist)
            _write_objects(sub, child, creation)
            sub.close()
            continue
        data = _data(normalize(child))
        if "/" in name.lstrip("/"):     # h5py creates the intermediate groups: leave it to it
            h5py.Group(oid).create_dataset(name, data=data, dtype=data.dtype)
            continue
        dataset = h5d.create(oid, name.encode("utf-8"), creation.types(data.dtype)[0],
                             creation.space(data.shape), dcpl=creation.dataset_plist)
        dataset.write(h5s.ALL, h5s.ALL, data)
        dataset.close()


def _data(value) -> np.ndarray:
    """A normalized value as the array h5py writes: strings as variable-length UTF-8."""
    if isinstance(value, (str, tuple)):
        return np.asarray(value if isinstance(value, str) else list(value), dtype=STRING)
    return np.asarray(value)
