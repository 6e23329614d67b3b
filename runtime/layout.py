"""Artifact layouts: what each kind stores, declared once, and the checks that use it.

A :class:`Layout` lists a kind's datasets and attributes (:class:`Entry`: path, dtype,
shape with symbolic dimensions, unit, one-line meaning) in :class:`Part` s that are present
together, always or under a :class:`Present` / :class:`AttrIs` condition.  The same
declaration checks the tree synth writes, the tree ``synth verify`` and the runtime read
(:meth:`Layout.check`), serves the readers' typed accessors (:meth:`Layout.array`,
:meth:`Layout.attr`, :meth:`Layout.strings`) and renders the tables of
``docs/artifact-format.md`` (:meth:`Layout.table`).

A shape is a tuple of dimensions: an int, a name (``"n"``), a product of ints and names
(``"2*n"``, ``"M*m"``) or ``None`` (any length).  :meth:`Layout.check` binds every name to
the first size it meets (or to the value of an int attribute declared with ``defines``) and
requires every other occurrence to agree; any failure is an :class:`ArtifactError` naming
the path and the expected vs actual dtype or shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group, normalize
from runtime.errors import ArtifactError

#: numpy dtype kinds each declared dtype accepts.
DTYPE_KINDS = {"float64": "f", "int64": "iu", "bool": "b"}
#: The subtrees whose every dataset and attribute must be declared.
DECLARED_TREES = ("problem", "solution")


@dataclass(frozen=True)
class Entry:
    """One dataset (``attr`` None) or one attribute ``attr`` of the group at ``path``.

    ``dtype`` is ``float64``, ``int64``, ``bool`` or ``str`` (a string has shape (), a list
    of k strings shape (k,)); ``bound`` is ``""``, ``"> 0"`` or ``">= 0"``; a float entry
    must be finite unless ``finite`` is False; ``defines`` names the dimension an int scalar
    attribute sets.
    """

    path: str
    dtype: str
    shape: tuple = ()
    unit: str = ""
    meaning: str = ""
    attr: str | None = None
    bound: str = ""
    finite: bool = True
    defines: str = ""

    @property
    def where(self) -> str:
        """The entry as messages and the docs name it: ``/a/b`` or ``/a/b attr x``."""
        return f"/{self.path}" + (f" attr {self.attr}" if self.attr else "")


@dataclass(frozen=True)
class Present:
    """Holds when the group or dataset at ``path`` exists."""

    path: str

    def holds(self, root: Group) -> bool:
        return root.has(self.path)

    @property
    def text(self) -> str:
        return f"when /{self.path} exists"


@dataclass(frozen=True)
class AttrIs:
    """Holds when attribute ``name`` of the group at ``path`` equals ``value``."""

    path: str
    name: str
    value: str

    def holds(self, root: Group) -> bool:
        group = root.get(self.path) if root.has(self.path) else None
        return isinstance(group, Group) and group.attrs.get(self.name) == self.value

    @property
    def text(self) -> str:
        return f"when /{self.path} attr {self.name} is `{self.value}`"


@dataclass(frozen=True)
class AnyStored:
    """Holds when any of ``entries`` is stored: the condition of an optional part whose entries
    have no group of their own, so that a deleted one is reported missing rather than the
    others undeclared."""

    entries: tuple[Entry, ...]

    def holds(self, root: Group) -> bool:
        return any(_stored(root, entry) for entry in self.entries)

    @property
    def text(self) -> str:
        return "when any of them is stored"


def _stored(root: Group, entry: Entry) -> bool:
    if not root.has(entry.path):
        return False
    if entry.attr is None:
        return True
    node = root.get(entry.path)
    return isinstance(node, Group) and entry.attr in node.attrs


@dataclass(frozen=True)
class Part:
    """Entries stored together: always (``when`` None) or when the condition holds."""

    entries: tuple[Entry, ...]
    when: Present | AttrIs | AnyStored | None = None


def _value(root: Group, entry: Entry):
    """The normalized stored value of ``entry``; ArtifactError naming it if it is absent."""
    node = root.get(entry.path)
    if entry.attr is None:
        if isinstance(node, Group):
            raise ArtifactError(f"'{entry.where}' is a group, expected a {entry.dtype} dataset")
        return normalize(node)
    if not isinstance(node, Group) or entry.attr not in node.attrs:
        raise ArtifactError(f"'/{entry.path}' has no attribute '{entry.attr}'")
    return normalize(node.attrs[entry.attr])


def _checked_shape(entry: Entry, value) -> tuple[int, ...]:
    """The shape of ``value`` after its dtype, rank, bound and finiteness are checked."""
    if entry.dtype == "str":
        if not isinstance(value, (str, tuple)):
            raise ArtifactError(f"'{entry.where}' is {_dtype_name(value)}, expected str")
        shape = () if isinstance(value, str) else (len(value),)
    else:
        if isinstance(value, (str, tuple)) or value.dtype.kind not in DTYPE_KINDS[entry.dtype]:
            raise ArtifactError(f"'{entry.where}' is {_dtype_name(value)}, expected {entry.dtype}")
        shape = value.shape
    if len(shape) != len(entry.shape):
        raise ArtifactError(f"'{entry.where}' has shape {shape}, expected {_text(entry.shape)}")
    if entry.dtype == "float64" and entry.finite and not np.all(np.isfinite(value)):
        raise ArtifactError(f"'{entry.where}' has non-finite entries")
    if entry.bound and not np.all(value > 0 if entry.bound == "> 0" else value >= 0):
        shown = f" = {float(value)!r}" if not shape else ""
        raise ArtifactError(f"'{entry.where}'{shown} must be {entry.bound}")
    return shape


def _dtype_name(value) -> str:
    if isinstance(value, str):
        return "str"
    if isinstance(value, tuple):
        return "a list of strings"
    return str(value.dtype)


def _size(token, dims: dict) -> int | None:
    """The size a dimension token stands for under ``dims`` (None: any, or not yet bound)."""
    if token is None or isinstance(token, int):
        return token
    factors = [int(f) if f.isdigit() else dims.get(f) for f in token.split("*")]
    return None if None in factors else math.prod(factors)


def _text(shape: tuple) -> str:
    """A symbolic shape as the docs write it: (n, n), (G, nx, nx), (M*m,)."""
    tokens = ["·" if t is None else str(t) for t in shape]
    return "(" + ", ".join(tokens) + ("," if len(tokens) == 1 else "") + ")"


@dataclass(frozen=True)
class Layout:
    """The datasets and attributes of one kind's ``/problem`` and ``/solution``."""

    kind: str
    parts: tuple[Part, ...]

    def entries(self):
        """Every declared entry, in declaration order."""
        return (entry for part in self.parts for entry in part.entries)

    def entry(self, path: str, attr: str | None = None) -> Entry:
        """The declaration of a dataset or attribute; LookupError if the kind has none."""
        for entry in self.entries():
            if entry.path == path and entry.attr == attr:
                return entry
        raise LookupError(f"'/{path}'{f' attr {attr}' if attr else ''} is not declared in "
                          f"the {self.kind} layout")

    def check(self, root: Group) -> dict[str, int]:
        """Check ``root`` against the layout and return the dimensions it resolves.

        Raises
        ------
        ArtifactError
            Naming the path: a declared entry of a present part is missing or has the wrong
            dtype, rank, size, sign or non-finite values; or an entry under ``/problem`` or
            ``/solution`` is not declared.
        """
        present = [(entry, _value(root, entry)) for part in self.parts
                   if part.when is None or part.when.holds(root) for entry in part.entries]
        dims, sources = {}, {}
        shapes = []
        for entry, value in present:
            shape = _checked_shape(entry, value)
            shapes.append((entry, shape))
            if entry.defines:
                dims.setdefault(entry.defines, int(value))
                sources.setdefault(entry.defines, entry.where)
            for token, size in zip(entry.shape, shape):
                if isinstance(token, str) and token.isidentifier() and token not in dims:
                    dims[token], sources[token] = size, entry.where
        for entry, shape in shapes:
            expected = tuple(_size(t, dims) for t in entry.shape)
            if any(e is not None and e != s for e, s in zip(expected, shape)):
                names = sorted({f for t in entry.shape if isinstance(t, str)
                                for f in t.split("*") if f in dims})
                bound = ", ".join(f"{f} = {dims[f]} from '{sources[f]}'" for f in names)
                raise ArtifactError(f"'{entry.where}' has shape {shape}, expected "
                                    f"{_text(entry.shape)}" + (f" with {bound}" if bound else ""))
        declared = {(entry.path, entry.attr) for entry, _ in present}
        for path, attr in _stored_entries(root):
            if (path, attr) not in declared:
                where = f"/{path}" + (f" attr {attr}" if attr else "")
                raise ArtifactError(f"'{where}' is not part of the {self.kind} artifact layout")
        return dims

    def array(self, artifact: Artifact, path: str) -> np.ndarray:
        """The numeric dataset at ``path``, dtype, rank, bound and finiteness checked."""
        return self._read(artifact, self.entry(path))

    def attr(self, artifact: Artifact, path: str, name: str):
        """Attribute ``name`` of the group at ``path``: a float, int, bool or str for a
        scalar, an array otherwise; checked like :meth:`array`."""
        entry = self.entry(path, name)
        value = self._read(artifact, entry)
        if entry.dtype == "str" or entry.shape:
            return value
        return {"float64": float, "int64": int, "bool": bool}[entry.dtype](value)

    def strings(self, artifact: Artifact, path: str) -> tuple[str, ...]:
        """The list of strings at ``path``."""
        return self._read(artifact, self.entry(path))

    @staticmethod
    def _read(artifact: Artifact, entry: Entry):
        value = _value(artifact.root, entry)
        _checked_shape(entry, value)
        return value

    def table(self) -> str:
        """The kind's Markdown table for ``docs/artifact-format.md``."""
        lines = ["| path | dtype | shape | unit | meaning |", "|---|---|---|---|---|"]
        for part in self.parts:
            when = f" ({part.when.text})" if part.when is not None else ""
            for e in part.entries:
                dtype = e.dtype + (f" {e.bound}" if e.bound else "")
                shape = "scalar" if not e.shape else _text(e.shape)
                meaning = e.meaning + (f"; sets {e.defines}" if e.defines else "") + when
                lines.append(f"| `{e.where}` | {dtype} | {shape} | {e.unit or '–'} | {meaning} |")
        return "\n".join(lines)


def _stored_entries(root: Group):
    """(path, attr) of every dataset (attr None) and attribute under the declared trees."""
    def walk(group: Group, path: str):
        for name in group.attrs:
            yield path, name
        for name, child in group.items.items():
            child_path = f"{path}/{name}"
            if isinstance(child, Group):
                yield from walk(child, child_path)
            else:
                yield child_path, None
    for top in DECLARED_TREES:
        node = root.items.get(top)
        if isinstance(node, Group):
            yield from walk(node, top)
