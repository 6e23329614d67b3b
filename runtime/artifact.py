"""The artifact contract (format_version 2): in-memory tree, content hash, and reader.

An artifact is an HDF5 file whose content is a tree of groups with attributes and
datasets.  ``content_sha256`` hashes a canonical serialization of every dataset and
attribute except itself and the signature, so the reader can refuse any file that was
truncated or corrupted after it was written.  The hash is unkeyed: anyone can edit a file
and re-hash it.  Tampering is detected only by ``signature_hmac_sha256``, an HMAC-SHA256 of
the content hash under a key the builder and the loader share (:func:`signature`).

Artifacts are untrusted input.  Before any data is read, the reader walks the file's links
once (h5py's low-level calls, each object's header, attributes and links asked once; the
values are then read from what the walk opened) and refuses soft and external links, external and virtual storage, a second link to an
object already visited, and a total size (elements × item size of every dataset and
attribute) above :data:`MAX_BYTES`; reading stops after :data:`MAX_SECONDS`.  Values are
restricted to float64, int64 and bool arrays and UTF-8 strings; anything else is refused as
foreign.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from h5py import h5, h5a, h5d, h5g, h5l, h5o, h5p, h5s, h5t

from runtime.errors import ArtifactError

FORMAT = "synth-artifact"
FORMAT_VERSION = 2
HASH_ATTR = "content_sha256"
SIGNATURE_ATTR = "signature_hmac_sha256"
#: Root attributes the content hash does not cover (they are derived from it).
UNHASHED = (HASH_ATTR, SIGNATURE_ATTR)
#: The root attributes every artifact carries and the type each must have.
ROOT_TYPES = {"format": "str", "format_version": "int", "kind": "str", "name": "str",
              "synth_version": "str", "spec_sha256": "str", HASH_ATTR: "str", "verified": "bool"}
MAX_DEPTH = 12
#: Links plus attributes in one file.
MAX_OBJECTS = 100_000
#: Elements × item size of every dataset and attribute, summed (the golden artifacts: < 4 MB).
MAX_BYTES = 256 * 2**20
MAX_SECONDS = 30.0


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


#: The dtypes of normalized arrays.
NORMAL_DTYPES = (np.dtype(np.float64), np.dtype(np.int64), np.dtype(bool))


def _normal(value):
    """:func:`normalize` ``value`` for reading only: an array that is already in its normal
    form (a C-ordered numpy array of a :data:`NORMAL_DTYPES` dtype) is returned itself,
    not copied."""
    if type(value) is np.ndarray and value.dtype in NORMAL_DTYPES and value.flags.c_contiguous:
        return value
    return normalize(value)


def content_hash(root: Group) -> str:
    """SHA-256 over every group, attribute and dataset except the root's :data:`UNHASHED`."""
    digest = hashlib.sha256()

    def feed(*parts: bytes | memoryview) -> None:
        for part in parts:
            digest.update((part.nbytes if isinstance(part, memoryview) else len(part)).to_bytes(8, "little"))
            digest.update(part)

    def value_bytes(value) -> tuple[bytes, ...]:
        value = _normal(value)
        if isinstance(value, str):
            return (b"str", value.encode("utf-8"))
        if isinstance(value, tuple):
            return (b"strs", str(len(value)).encode(), *(v.encode("utf-8") for v in value))
        arr = np.asarray(value)
        return (arr.dtype.str.encode(), repr(arr.shape).encode(), arr.data)

    def walk(group: Group, path: str) -> None:
        feed(b"G", path.encode("utf-8"))
        for name in sorted(group.attrs):
            if path == "/" and name in UNHASHED:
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


def signature(key: bytes, digest: str) -> str:
    """HMAC-SHA256 under ``key`` of the content hash ``digest`` (hex)."""
    _check_key(key)
    return hmac.new(key, digest.encode("ascii"), hashlib.sha256).hexdigest()


def _check_key(key) -> None:
    if not isinstance(key, bytes) or not key:
        raise TypeError("an artifact key must be non-empty bytes")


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
        return self.root.attrs["kind"]

    @property
    def verified(self) -> bool:
        return bool(self.root.attrs["verified"])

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


def read_artifact(path: str | Path, *, allow_unverified: bool = False,
                  key: bytes | None = None) -> Artifact:
    """Read an artifact and refuse it, saying why, if it is not a sound synth artifact.

    With ``key``, refuse it also unless it is signed with that key (:func:`signature`).
    """
    path = Path(path)
    if key is not None:
        _check_key(key)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such artifact file")
    try:
        root = _read_file(path)
        _check_root(root, key)
    except ArtifactError as exc:
        raise ArtifactError(f"{path}: {exc}") from None
    if not root.attrs["verified"] and not allow_unverified:
        raise ArtifactError(f"{path}: its certificate failed (verified=false); "
                            "pass allow_unverified=True to load it anyway")
    return Artifact(str(path), root)


def _read_file(path: Path) -> Group:
    """The tree of the HDF5 file at ``path``, its structure and size checked before any data."""
    deadline = time.monotonic() + MAX_SECONDS
    try:
        with h5py.File(path, "r") as handle:
            root, types = _Object("/", h5o.open(handle.id, b"/")), _Types()
            _check_structure(root, types, deadline)
            tree = _read_group(root, types, deadline)
            del root        # its handles close now, not in the search of the file's close
            return tree
    except ArtifactError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise ArtifactError(f"not a readable HDF5 file (truncated or corrupt?): {exc}") from None


@dataclass
class _Stored:
    """The dtype and shape (None: an empty dataspace) of an attribute or a dataset, as the
    structure walk found them."""

    dtype: np.dtype
    shape: tuple | None

    @classmethod
    def of(cls, handle, types: "_Types") -> "_Stored":
        """Of the open ``h5a.AttrID`` or ``h5d.DatasetID`` ``handle``."""
        return cls(types.dtype(handle.get_type()), handle.shape)


class _Types:
    """The datatypes of one file: the numpy dtype of each distinct numeric file datatype,
    converted once (most files hold three: float64, int64 and bool), and the memory datatype
    of each dtype read."""

    #: The type classes whose equality (``H5Tequal``) implies equal numpy dtypes: not the
    #: strings, whose equality ignores the character set of variable-length ones.
    CACHED = (h5t.TypeFloatID, h5t.TypeIntegerID, h5t.TypeEnumID)

    def __init__(self):
        self._dtypes: list[tuple[h5t.TypeID, np.dtype]] = []
        self._memory: dict = {}

    def dtype(self, file_type: h5t.TypeID) -> np.dtype:
        """The numpy dtype of ``file_type``."""
        if not isinstance(file_type, self.CACHED):
            return file_type.dtype
        for known, dtype in self._dtypes:
            if known.equal(file_type):
                return dtype
        dtype = file_type.dtype
        self._dtypes.append((file_type, dtype))
        return dtype

    def memory(self, dtype: np.dtype) -> h5t.TypeID:
        """The memory datatype h5py reads ``dtype`` with."""
        key = (dtype, h5py.check_string_dtype(dtype))
        if key not in self._memory:
            self._memory[key] = h5t.py_create(dtype)
        return self._memory[key]


@dataclass
class _Object:
    """One object of the file as the structure walk found it: its path, its low-level handle
    (``h5g.GroupID`` or ``h5d.DatasetID``), its attributes (name, name as stored, dtype and
    shape) and, for a group, its children in name order (``value`` for a dataset)."""

    path: str
    oid: object
    attrs: list[tuple[str, bytes, _Stored]] = field(default_factory=list)
    children: list[tuple[str, "_Object"]] | None = None
    value: _Stored | None = None


def _check_structure(root: _Object, types: _Types, deadline: float) -> None:
    """Refuse what a sound artifact never holds, reading no data: links other than hard ones,
    a second link to one object, external or virtual storage, foreign types, deep nesting,
    and more than :data:`MAX_OBJECTS` entries or :data:`MAX_BYTES` bytes in all.

    One pass with h5py's low-level calls: each object's header once (``h5o.get_info``:
    address and type), its attributes' names in one iteration, a group's links in one
    iteration.  Fills ``attrs``, ``children`` and ``value`` of every object, so that reading
    the values asks no name, dtype or shape again and opens only the attributes again (see
    :func:`_attributes`)."""
    seen, objects, total = set(), 0, 0
    pending = [(root, 0)]
    while pending:
        node, depth = pending.pop()
        _check_time(deadline)
        info = h5o.get_info(node.oid)
        if info.addr in seen:
            raise ArtifactError(f"'{node.path}' is a second link to an object already read")
        seen.add(info.addr)
        plist = node.oid.get_create_plist()
        node.attrs = _attributes(node.oid, plist, types)
        objects += len(node.attrs)
        total += sum(_nbytes(stored, f"attribute '{name}' of '{node.path}'")
                     for name, _, stored in node.attrs)
        if info.type == h5o.TYPE_DATASET:
            total += _dataset_bytes(node, plist, types)
        else:
            if depth > MAX_DEPTH:
                raise ArtifactError(f"'{node.path}': groups nested too deeply")
            node.children = _hard_children(node)
            objects += len(node.children)
            pending.extend((child, depth + 1) for _, child in node.children)
        if objects > MAX_OBJECTS or total > MAX_BYTES:
            raise ArtifactError(f"too large: more than {MAX_OBJECTS} entries or "
                                f"{MAX_BYTES // 2**20} MiB of values")


def _attributes(oid, plist, types: _Types) -> list[tuple[str, bytes, _Stored]]:
    """The attributes of the object ``oid`` (creation properties ``plist``) in the order h5py
    lists them: by creation order where the object tracks it, by name otherwise.

    The names come from one iteration; each attribute is opened by name and closed at once:
    HDF5 searches the attributes already open at every open (quadratic in their number, as is
    opening by index, which sorts the densely stored ones at every call)."""
    tracked = plist.get_attr_creation_order() & h5p.CRT_ORDER_TRACKED
    names: list[bytes] = []
    h5a.iterate(oid, names.append, index_type=h5.INDEX_CRT_ORDER if tracked else h5.INDEX_NAME)
    return [(_name(raw), raw, _Stored.of(h5a.open(oid, raw), types)) for raw in names]


def _hard_children(group: _Object) -> list[tuple[str, _Object]]:
    """The children of ``group`` in name order, each refused unless it is a hard link to a
    group or a dataset."""
    links: list[tuple[bytes, int]] = []
    group.oid.links.iterate(lambda name, link: links.append((name, link.type)), info=True)
    children = []
    for raw, link_type in links:
        name = _name(raw)
        where = f"{group.path.rstrip('/')}/{name}"
        if link_type != h5l.TYPE_HARD:
            kind = {h5l.TYPE_SOFT: "a soft", h5l.TYPE_EXTERNAL: "an external"}.get(link_type,
                                                                                  "a user-defined")
            raise ArtifactError(f"'{where}' is {kind} link (artifacts hold their content themselves)")
        child = h5o.open(group.oid, raw)
        if not isinstance(child, (h5g.GroupID, h5d.DatasetID)):
            raise ArtifactError(f"'{where}' is neither a group nor a dataset")
        children.append((name, _Object(where, child)))
    return children


def _name(raw: bytes) -> str:
    """A link or attribute name (UTF-8; one that is not raises the ValueError that
    :func:`_read_file` reports as an unreadable file)."""
    return raw.decode("utf-8")


def _dataset_bytes(node: _Object, plist: h5p.PropDCID, types: _Types) -> int:
    """The dataset's size in memory, refusing storage outside the file (``plist``: its
    creation properties); sets ``node.value``."""
    if plist.get_layout() == h5d.VIRTUAL:
        raise ArtifactError(f"dataset '{node.path}' is virtual (it reads other files)")
    if plist.get_external_count() > 0:
        raise ArtifactError(f"dataset '{node.path}' has external storage (it reads other files)")
    node.value = _Stored.of(node.oid, types)
    return _nbytes(node.value, f"dataset '{node.path}'")


def _nbytes(stored: _Stored, what: str) -> int:
    """Elements × item size of a dataset or attribute, refusing foreign types."""
    dtype = stored.dtype
    if dtype.kind not in "fiub" and h5py.check_string_dtype(dtype) is None:
        raise ArtifactError(f"{what}: unsupported value type {dtype} in artifact")
    return math.prod(stored.shape or ()) * dtype.itemsize


def _check_time(deadline: float) -> None:
    if time.monotonic() > deadline:
        raise ArtifactError(f"reading took longer than {MAX_SECONDS:g} s")


def _read_group(node: _Object, types: _Types, deadline: float) -> Group:
    """The tree below ``node``: its attributes and its children's values, each read once."""
    _check_time(deadline)
    group = Group({name: _read_value(_value(h5a.open(node.oid, raw), stored, types, attribute=True),
                                     f"attribute '{name}'")
                   for name, raw, stored in node.attrs})
    for name, child in node.children:
        if child.children is not None:
            group.items[name] = _read_group(child, types, deadline)
        else:
            group.items[name] = _read_value(_value(child.oid, child.value, types, attribute=False),
                                            f"dataset '{child.path}'")
    return group


def _value(handle, stored: _Stored, types: _Types, attribute: bool):
    """A stored value as h5py reads it: ``attrs[name]`` for an attribute (variable-length
    strings decoded as UTF-8, strictly: h5py's surrogate escapes would only fail later, in
    the content hash's encoding), ``dataset.asstr()[()]`` for a string
    dataset (decoded strictly, in the encoding the file declares) and ``dataset[()]``
    otherwise; a scalar as a numpy scalar (or str), an empty dataspace as ``h5py.Empty``."""
    if stored.shape is None:
        return h5py.Empty(stored.dtype)
    arr = np.zeros(stored.shape, dtype=stored.dtype)
    string = h5py.check_string_dtype(stored.dtype)
    if arr.size:
        if attribute:
            handle.read(arr, mtype=types.memory(stored.dtype))
        else:
            handle.read(h5s.ALL, h5s.ALL, arr, types.memory(stored.dtype))
    if string is None:
        return arr[()] if arr.ndim == 0 else arr
    if attribute:
        if string.length is not None:
            return arr[()] if arr.ndim == 0 else arr
        text = [b.decode("utf-8") for b in arr.flat]
        return text[0] if arr.ndim == 0 else np.array(text, dtype=object).reshape(arr.shape)
    if arr.ndim == 0:
        return arr[()].decode(string.encoding)
    return np.array([b.decode(string.encoding) for b in arr.flat], dtype=object).reshape(arr.shape)


def _check_root(root: Group, key: bytes | None) -> None:
    """The format, version, hash, (with ``key``) signature, root attribute types and the
    certificate verdict, each refused with a message that says which."""
    attrs = root.attrs
    if not isinstance(attrs.get("format"), str) or attrs["format"] != FORMAT:
        raise ArtifactError(f"not a synth artifact (format attribute is {_shown(attrs.get('format'))!r})")
    version = attrs.get("format_version")
    if not _is_scalar(version, "i") or int(version) != FORMAT_VERSION:
        hint = ("it was written by an older synth: rebuild it from its spec with 'synth build'"
                if _is_scalar(version, "i") and int(version) < FORMAT_VERSION
                else f"this runtime reads {FORMAT_VERSION}")
        raise ArtifactError(f"format_version {_shown(version)!r} is not supported ({hint})")
    digest = content_hash(root)
    if not isinstance(attrs.get(HASH_ATTR), str) or attrs[HASH_ATTR] != digest:
        raise ArtifactError("content hash mismatch: the file was modified or corrupted after it was written")
    if key is not None:
        _check_signature(attrs.get(SIGNATURE_ATTR), key, digest)
    for name, kind in ROOT_TYPES.items():
        _check_type(attrs.get(name), kind, f"root attribute '{name}'")
    certificate = root.items.get("certificate")
    if not isinstance(certificate, Group):
        raise ArtifactError("artifact has no '/certificate' group")
    _check_type(certificate.attrs.get("passed"), "bool", "'/certificate' attribute 'passed'")
    if bool(certificate.attrs["passed"]) != bool(attrs["verified"]):
        raise ArtifactError(f"root attribute verified={bool(attrs['verified'])} contradicts "
                            f"'/certificate' passed={bool(certificate.attrs['passed'])}")


def _check_signature(stored, key: bytes, digest: str) -> None:
    if stored is None:
        raise ArtifactError(f"it is not signed ({SIGNATURE_ATTR} is missing) and a key was given")
    if not isinstance(stored, str) or not hmac.compare_digest(stored, signature(key, digest)):
        raise ArtifactError("its signature does not match the key (wrong key, or content "
                            "changed and re-hashed)")


def _check_type(value, kind: str, what: str) -> None:
    ok = isinstance(value, str) if kind == "str" else _is_scalar(value, kind[0])
    if not ok:
        found = "missing" if value is None else repr(_shown(value))
        raise ArtifactError(f"{what} is {found}, expected a {kind}")


def _is_scalar(value, dtype_kind: str) -> bool:
    """Whether ``value`` is a normalized scalar of numpy dtype kind ``dtype_kind``."""
    return isinstance(value, (np.ndarray, np.generic)) and np.ndim(value) == 0 \
        and value.dtype.kind == dtype_kind


def _shown(value):
    """A stored value as a message shows it: scalars as Python values, long ones cut."""
    if isinstance(value, (np.ndarray, np.generic)) and np.ndim(value) == 0:
        return value.item()
    if value is None or isinstance(value, str) and len(value) <= 60:
        return value
    text = value if isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _read_value(raw, what: str):
    if isinstance(raw, bytes):
        raw = raw.decode("utf-8")
    try:
        return _normal(raw)             # a value just read: no one else holds it
    except ArtifactError as exc:
        raise ArtifactError(f"{what}: {exc}") from None
