"""The artifact contract (format_version 2): in-memory tree, content hash, and reader.

An artifact is an HDF5 file whose content is a tree of groups with attributes and
datasets.  ``content_sha256`` hashes a canonical serialization of every dataset and
attribute except itself, so the reader can refuse any file that was truncated, corrupted
or edited after it was written.  Values are restricted to float64, int64 and bool arrays
and UTF-8 strings; anything else is refused as foreign.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from runtime.errors import ArtifactError

FORMAT = "synth-artifact"
FORMAT_VERSION = 2
HASH_ATTR = "content_sha256"
MAX_DEPTH = 12
MAX_ELEMENTS = 50_000_000


@dataclass
class Group:
    """A group of the artifact tree: attributes and named children (groups or datasets)."""

    attrs: dict = field(default_factory=dict)
    items: dict = field(default_factory=dict)

    def group(self, path: str) -> "Group":
        """The subgroup at ``path`` ('a/b'), created if absent."""
        node = self
        for part in path.strip("/").split("/"):
            node = node.items.setdefault(part, Group())
            if not isinstance(node, Group):
                raise ArtifactError(f"'{path}' is a dataset, not a group")
        return node

    def get(self, path: str):
        """The group or dataset at ``path``; ArtifactError naming the path if it is absent."""
        node = self
        for part in path.strip("/").split("/"):
            if not isinstance(node, Group) or part not in node.items:
                raise ArtifactError(f"artifact has no '/{path.strip('/')}'")
            node = node.items[part]
        return node

    def has(self, path: str) -> bool:
        try:
            self.get(path)
        except ArtifactError:
            return False
        return True


def normalize(value):
    """The canonical in-memory form of an attribute or dataset value."""
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return tuple(value)
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    arr = np.asarray(value)
    if arr.dtype.kind == "b":
        return np.array(arr, dtype=bool, order="C")
    if arr.dtype.kind in "iu":
        return np.array(arr, dtype=np.int64, order="C")
    if arr.dtype.kind == "f":
        return np.array(arr, dtype=np.float64, order="C")
    if arr.dtype.kind in "OUS" and arr.size and all(isinstance(v, (str, bytes)) for v in arr.ravel()):
        return tuple(v.decode("utf-8") if isinstance(v, bytes) else v for v in arr.ravel())
    raise ArtifactError(f"unsupported value type {arr.dtype} in artifact")


def content_hash(root: Group) -> str:
    """SHA-256 over every group, attribute and dataset except ``content_sha256`` itself."""
    digest = hashlib.sha256()

    def feed(*parts: bytes) -> None:
        for part in parts:
            digest.update(len(part).to_bytes(8, "little"))
            digest.update(part)

    def value_bytes(value) -> tuple[bytes, ...]:
        value = normalize(value)
        if isinstance(value, str):
            return (b"str", value.encode("utf-8"))
        if isinstance(value, tuple):
            return (b"strs", str(len(value)).encode(), *(v.encode("utf-8") for v in value))
        arr = np.asarray(value)
        return (arr.dtype.str.encode(), repr(arr.shape).encode(), arr.tobytes(order="C"))

    def walk(group: Group, path: str) -> None:
        feed(b"G", path.encode("utf-8"))
        for name in sorted(group.attrs):
            if path == "/" and name == HASH_ATTR:
                continue
            feed(b"A", name.encode("utf-8"), *value_bytes(group.attrs[name]))
        for name in sorted(group.items):
            child = group.items[name]
            child_path = path.rstrip("/") + "/" + name
            if isinstance(child, Group):
                walk(child, child_path)
            else:
                feed(b"D", child_path.encode("utf-8"), *value_bytes(child))

    walk(root, "/")
    return digest.hexdigest()


@dataclass(frozen=True)
class Artifact:
    """A loaded, hash-checked artifact."""

    path: str
    root: Group

    @property
    def attrs(self) -> dict:
        return self.root.attrs

    @property
    def kind(self) -> str:
        return str(self.root.attrs["kind"])

    @property
    def verified(self) -> bool:
        return bool(self.root.attrs.get("verified", False))

    def array(self, path: str, shape: tuple | None = None) -> np.ndarray:
        """A float dataset, checked finite and (where given) of the expected shape."""
        value = self.root.get(path)
        if isinstance(value, Group) or isinstance(value, (str, tuple)) or value.dtype.kind != "f":
            raise ArtifactError(f"'/{path}' is not a numeric dataset")
        if shape is not None and (value.ndim != len(shape) or any(
                s is not None and s != a for s, a in zip(shape, value.shape))):
            raise ArtifactError(f"'/{path}' has shape {value.shape}, expected "
                                f"{tuple('*' if s is None else s for s in shape)}")
        if not np.all(np.isfinite(value)):
            raise ArtifactError(f"'/{path}' has non-finite entries")
        return value


def read_artifact(path: str | Path, *, allow_unverified: bool = False) -> Artifact:
    """Read an artifact and refuse it, saying why, if it is not a sound synth artifact."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such artifact file")
    try:
        with h5py.File(path, "r") as handle:
            root = _read_group(handle, 0)
    except ArtifactError as exc:
        raise ArtifactError(f"{path}: {exc}") from None
    except (OSError, KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise ArtifactError(f"{path}: not a readable HDF5 file (truncated or corrupt?): {exc}") from None
    attrs = root.attrs
    if attrs.get("format") != FORMAT:
        raise ArtifactError(f"{path}: not a synth artifact (format attribute is {attrs.get('format')!r})")
    version = attrs.get("format_version")
    integral = isinstance(version, np.ndarray) and version.ndim == 0 and version.dtype.kind == "i"
    if not integral or int(version) != FORMAT_VERSION:
        hint = ("it was written by an older synth: rebuild it from its spec with 'synth build'"
                if integral and int(version) < FORMAT_VERSION else f"this runtime reads {FORMAT_VERSION}")
        shown = version.item() if isinstance(version, np.ndarray) and version.ndim == 0 else version
        raise ArtifactError(f"{path}: format_version {shown!r} is not supported ({hint})")
    stored = attrs.get(HASH_ATTR)
    if not isinstance(stored, str) or stored != content_hash(root):
        raise ArtifactError(f"{path}: content hash mismatch: the file was modified or corrupted after it was written")
    if "kind" not in attrs:
        raise ArtifactError(f"{path}: artifact has no 'kind' attribute")
    if not bool(attrs.get("verified", False)) and not allow_unverified:
        raise ArtifactError(f"{path}: its certificate failed (verified=false); "
                            "pass allow_unverified=True to load it anyway")
    return Artifact(str(path), root)


def _read_group(handle, depth: int) -> Group:
    if depth > MAX_DEPTH:
        raise ArtifactError("groups nested too deeply")
    group = Group({name: _read_value(handle.attrs[name], f"attribute '{name}'")
                   for name in handle.attrs})
    for name, child in handle.items():
        if isinstance(child, h5py.Group):
            group.items[name] = _read_group(child, depth + 1)
        elif isinstance(child, h5py.Dataset):
            if child.size > MAX_ELEMENTS:
                raise ArtifactError(f"dataset '{child.name}' is too large ({child.size} elements)")
            raw = child.asstr()[()] if child.dtype.kind in "OS" else child[()]
            group.items[name] = _read_value(raw, f"dataset '{child.name}'")
        else:
            raise ArtifactError(f"'{name}' is neither a group nor a dataset")
    return group


def _read_value(raw, what: str):
    if isinstance(raw, bytes):
        raw = raw.decode("utf-8")
    try:
        return normalize(raw)
    except ArtifactError as exc:
        raise ArtifactError(f"{what}: {exc}") from None
