"""YAML spec loading and typed, located access to its fields.

Specs are untrusted input.  The text is parsed with PyYAML's safe loader; aliases, custom
tags and duplicate keys are refused.  Every accessor of :class:`Section` either returns a
clean value (float arrays for matrices, radians for angles) or raises a :class:`SpecError`
naming the file, line, key path and expected form.  A section remembers which keys were
read so that :meth:`Section.finish` can refuse unknown ones.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from synth.errors import SpecError

MAX_SPEC_BYTES = 1_000_000
_MISSING = object()


class _SpecLoader(yaml.SafeLoader):
    """PyYAML's safe loader that also reads exponent floats without a dot or an exponent sign
    (``1e-3``, ``1.0e6``) as numbers: YAML 1.1 makes them strings, YAML 1.2 and users do not."""


_SpecLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


@dataclass(frozen=True)
class Spec:
    """A parsed spec: its text, data, and the source line of every key path."""

    file: str
    text: str
    data: dict
    lines: dict = field(repr=False)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    @property
    def root(self) -> "Section":
        return Section(self, (), self.data)

    def error(self, message: str, path: tuple = (), expected: str | None = None) -> SpecError:
        return SpecError(message, file=self.file, line=self._line(path),
                         path=".".join(str(p) for p in path) or None, expected=expected)

    def _line(self, path: tuple) -> int | None:
        while path and path not in self.lines:
            path = path[:-1]
        return self.lines.get(path)


def load_spec(path: str | Path) -> Spec:
    """Read and parse a spec file; see :func:`parse_spec`."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot read spec: {exc.strerror}", file=str(path)) from None
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(f"spec is {len(raw)} bytes, more than the {MAX_SPEC_BYTES} allowed", file=str(path))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"spec is not UTF-8 text (byte {exc.start})", file=str(path)) from None
    return parse_spec(text, str(path))


def parse_spec(text: str, file: str = "<spec>") -> Spec:
    """Parse spec text into a :class:`Spec` whose top level is a mapping with a ``kind``."""
    try:
        _refuse_anchors(text, file)
        node = yaml.compose(text, Loader=_SpecLoader)
        lines: dict = {}
        _index_lines(node, (), lines, file)
        data = yaml.load(text, Loader=_SpecLoader)  # safe: _SpecLoader is a yaml.SafeLoader
    except SpecError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise SpecError(f"malformed YAML: {exc.problem or exc.context}", file=file,
                        line=mark.line + 1 if mark else None) from None
    except (yaml.YAMLError, RecursionError, ValueError, TypeError, OverflowError) as exc:
        raise SpecError(f"malformed YAML: {type(exc).__name__}", file=file) from None
    if not isinstance(data, dict):
        raise SpecError("a spec must be a mapping of keys to values", file=file, line=1,
                        expected="'kind: ...' and the kind's sections")
    return Spec(file, text, data, lines)


def _refuse_anchors(text: str, file: str) -> None:
    """Refuse anchors and aliases before composing: they are never needed in a spec, and
    nested aliases expand exponentially (a "billion laughs" document)."""
    for event in yaml.parse(text, Loader=_SpecLoader):
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
            raise SpecError("YAML aliases and anchors are not allowed in specs", file=file,
                            line=event.start_mark.line + 1)


def _index_lines(node, path: tuple, lines: dict, file: str) -> None:
    """Record the line of every key path; refuse duplicate and non-string keys."""
    if node is None:
        return
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        keys = set()
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag != "tag:yaml.org,2002:str":
                raise SpecError("keys must be plain strings", file=file,
                                line=key_node.start_mark.line + 1,
                                path=".".join(map(str, path)) or None)
            if key_node.value in keys:
                raise SpecError(f"duplicate key '{key_node.value}'", file=file,
                                line=key_node.start_mark.line + 1,
                                path=".".join(map(str, path)) or None)
            keys.add(key_node.value)
            _index_lines(value_node, path + (key_node.value,), lines, file)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _index_lines(item, path + (i,), lines, file)


class Section:
    """A mapping inside a spec, with typed accessors that raise located errors."""

    def __init__(self, spec: Spec, path: tuple, value: Any):
        self.spec, self.path = spec, path
        if not isinstance(value, dict):
            raise spec.error(f"expected a mapping, got {_describe(value)}", path, "a mapping of keys")
        self.value = value
        self._read: set = set()

    # -- generic -----------------------------------------------------------------------
    def error(self, message: str, key: str | int | None = None, expected: str | None = None) -> SpecError:
        return self.spec.error(message, self.path + (() if key is None else (key,)), expected)

    def has(self, key: str) -> bool:
        return key in self.value

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self._read.add(key)
        if key not in self.value or self.value[key] is None:
            if default is _MISSING:
                raise self.error(f"missing required key '{key}'", key)
            return default
        return self.value[key]

    def section(self, key: str, *, optional: bool = False) -> "Section":
        """The mapping under ``key``; an absent optional section reads as empty (all defaults)."""
        value = self.raw(key, {} if optional else _MISSING)
        return Section(self.spec, self.path + (key,), value)

    def finish(self, also_allowed: Iterable[str] = ()) -> None:
        """Refuse keys that no accessor read (typos, unsupported options)."""
        unknown = sorted(set(self.value) - self._read - set(also_allowed))
        if unknown:
            allowed = sorted(self._read | set(also_allowed))
            raise self.error(f"unknown key '{unknown[0]}'", unknown[0],
                             "one of: " + ", ".join(allowed) if allowed else "no keys here")

    # -- scalars -----------------------------------------------------------------------
    def number(self, key: str, default: Any = _MISSING, *, min: float | None = None,
               max: float | None = None, strict_min: bool = False, unit: str = "") -> float:
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        return self._check_number(value, key, min, max, strict_min, unit)

    def integer(self, key: str, default: Any = _MISSING, *, min: int | None = None,
                max: int | None = None) -> int:
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"expected an integer, got {_describe(value)}", key, "an integer")
        if (min is not None and value < min) or (max is not None and value > max):
            raise self.error(f"{value} is out of range", key, _range_text(min, max, False))
        return value

    def string(self, key: str, default: Any = _MISSING, *, choices: Iterable[str] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {_describe(value)}", key, "a string")
        if choices is not None and value not in choices:
            raise self.error(f"'{value}' is not a valid choice", key, "one of: " + ", ".join(choices))
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(f"expected true or false, got {_describe(value)}", key, "true or false")
        return value

    # -- arrays --------------------------------------------------------------------------
    def vector(self, key: str, length: int | None = None, default: Any = _MISSING, *,
               degrees: bool = False, min: float | None = None, strict_min: bool = False,
               unit: str = "") -> np.ndarray:
        """A vector; a scalar is broadcast to ``length``. ``degrees`` converts to radians."""
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        if _is_number(value) and length is not None:
            value = [value] * length
        if not isinstance(value, list) or not value:
            raise self.error(f"expected a list of numbers, got {_describe(value)}", key,
                             f"a list of {length or 'n'} numbers")
        out = np.array([self._check_number(v, (key, i), min, None, strict_min, unit)
                        for i, v in enumerate(value)])
        if length is not None and out.size != length:
            raise self.error(f"expected {length} entries, got {out.size}", key, f"{length} numbers")
        return np.deg2rad(out) if degrees else out

    def matrix(self, key: str, shape: tuple[int | None, int | None] = (None, None),
               default: Any = _MISSING) -> np.ndarray:
        """A matrix in the spec shorthand: scalar s → s·I, flat list → diagonal, list of lists → full.

        ``shape`` gives the expected (rows, cols); ``None`` leaves a dimension free.  The
        scalar shorthand needs a known square size.
        """
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        return self._matrix_value(value, (key,), shape, "")

    def matrices(self, key: str, count: int | None = None,
                 shape: tuple[int | None, int | None] = (None, None), default: Any = _MISSING) -> np.ndarray:
        """A stack of matrices, one per Markov state (Sect. 6.2): an (N, r, c) float array.

        The value is a list of N matrices, each in the shorthand of :meth:`matrix`; all have
        the same shape.  A scalar entry takes its square size from ``shape`` or, failing
        that, from the stack's other entries.  ``count`` enforces N.  Errors name the
        offending entry (``A[2]``) and its line.
        """
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        expected = (f"a list of {count or 'N'} matrices (one per Markov state), each a scalar "
                    "(times identity), a list (diagonal) or a list of rows")
        if not isinstance(value, list) or not value:
            raise self.error(f"expected a list of matrices, got {_describe(value)}", key, expected)
        if count is not None and len(value) != count:
            raise self.error(f"expected {count} matrices, got {len(value)}", key, expected)
        stack: list = [None] * len(value)
        for i, item in enumerate(value):    # the first full or diagonal entry fixes the shape
            if not _is_number(item):
                stack[i] = self._matrix_value(item, (key, i), shape, f"{key}[{i}]: ")
                shape = stack[i].shape
        for i, item in enumerate(value):
            if stack[i] is None:
                stack[i] = self._matrix_value(item, (key, i), shape, f"{key}[{i}]: ")
        return np.stack(stack)

    def stochastic_matrix(self, key: str, size: int | None = None, tol: float = 1e-9,
                          default: Any = _MISSING) -> np.ndarray:
        """A transition probability matrix P (Sect. 6.2): square, p_ij in [0, 1], rows summing to 1.

        Given in the shorthand of :meth:`matrix`; a row whose sum is off 1 by more than ``tol``
        is refused naming the row (0-based, as in the key path), a negative entry naming row
        and column.
        """
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        expected = f"a {size or 'N'}x{size or 'N'} matrix with entries in [0, 1] and rows summing to 1"
        mat = self._square_matrix(value, key, size, expected)
        for bad, what in ((mat < 0, "is negative"), (mat > 1, "exceeds 1")):
            for i, j in zip(*np.nonzero(bad)):
                raise self.spec.error(f"{key}[{i}][{j}] = {mat[i, j]:g} {what}", self.path + (key, int(i), int(j)),
                                      expected)
        for i, total in enumerate(mat.sum(axis=1)):
            if abs(total - 1.0) > tol:
                raise self.spec.error(f"{key} row {i} sums to {total:.12g}", self.path + (key, i), expected)
        return mat

    def rate_matrix(self, key: str, size: int | None = None, tol: float = 1e-9,
                    default: Any = _MISSING) -> np.ndarray:
        """A transition rate matrix Λ (Sect. 6.5): λ_ij >= 0 for i != j and every row summing to 0.

        A row passes when |Σ_j λ_ij| <= ``tol`` · Σ_j |λ_ij| (relative to the row's magnitude,
        so an absorbing state's zero row passes).  Errors name the row (0-based, as in the
        key path), a negative off-diagonal rate its row and column.
        """
        value = self.raw(key, default)
        if value is default and default is not _MISSING:
            return value
        expected = f"a {size or 'N'}x{size or 'N'} matrix with off-diagonal rates >= 0 and rows summing to 0"
        mat = self._square_matrix(value, key, size, expected)
        off = mat - np.diag(np.diag(mat))
        for i, j in zip(*np.nonzero(off < 0)):
            raise self.spec.error(f"{key}[{i}][{j}] = {mat[i, j]:g} is a negative off-diagonal rate",
                                  self.path + (key, int(i), int(j)), expected)
        for i, row in enumerate(mat):
            if abs(row.sum()) > tol * np.abs(row).sum():
                raise self.spec.error(f"{key} row {i} sums to {row.sum():.12g}, not 0", self.path + (key, i),
                                      expected)
        return mat

    def sections(self, key: str, *, min_count: int = 0, optional: bool = False) -> list["Section"]:
        """The list of mappings under ``key``, each a :class:`Section` whose path is (key, i).

        Errors inside an item therefore name it (``cases.1.faults.0.time``) and its line.  An
        absent optional list reads as empty.
        """
        value = self.raw(key, [] if optional else _MISSING)
        expected = f"a list of {'at least ' + str(min_count) + ' ' if min_count else ''}mappings"
        if not isinstance(value, list):
            raise self.error(f"expected a list of mappings, got {_describe(value)}", key, expected)
        if len(value) < min_count:
            raise self.error(f"expected at least {min_count} entries, got {len(value)}", key, expected)
        return [Section(self.spec, self.path + (key, i), item) for i, item in enumerate(value)]

    # -- helpers -----------------------------------------------------------------------
    def _matrix_value(self, value, where: tuple, shape, label: str) -> np.ndarray:
        """The matrix shorthand of ``value`` found at ``where``; ``label`` prefixes messages."""
        rows, cols = shape
        expected = (f"a {rows or 'r'}x{cols or 'c'} matrix: a scalar (times identity), "
                    "a list (diagonal) or a list of rows")
        at = self.path + where
        if _is_number(value):
            size = rows if rows is not None else cols
            if size is None or (rows is not None and cols is not None and rows != cols):
                raise self.spec.error(f"{label}a scalar needs a known square size here", at, expected)
            return self._check_number(value, where, None, None, False, "") * np.eye(size)
        if not isinstance(value, list) or not value:
            raise self.spec.error(f"{label}expected a matrix, got {_describe(value)}", at, expected)
        if all(_is_number(v) for v in value):
            mat = np.diag([self._check_number(v, where + (i,), None, None, False, "") for i, v in enumerate(value)])
        elif all(isinstance(r, list) for r in value):
            width = len(value[0])
            if width == 0 or any(len(r) != width for r in value):
                raise self.spec.error(f"{label}rows have different lengths", at, expected)
            mat = np.array([[self._check_number(v, where + (i, j), None, None, False, "")
                             for j, v in enumerate(r)] for i, r in enumerate(value)])
        else:
            raise self.spec.error(f"{label}mixes numbers and rows", at, expected)
        if (rows is not None and mat.shape[0] != rows) or (cols is not None and mat.shape[1] != cols):
            raise self.spec.error(f"{label}has shape {_shape_text(mat)}", at, expected)
        return mat

    def _square_matrix(self, value, key: str, size: int | None, expected: str) -> np.ndarray:
        mat = self._matrix_value(value, (key,), (size, size), "")
        if mat.shape[0] != mat.shape[1]:
            raise self.error(f"is {_shape_text(mat)}, not square", key, expected)
        return mat

    def _check_number(self, value, key, min, max, strict_min, unit) -> float:
        where = key if isinstance(key, tuple) else (key,)
        unit_text = f" in {unit}" if unit else ""
        if not _is_number(value):
            raise self.spec.error(f"expected a number{unit_text}, got {_describe(value)}",
                                  self.path + where, f"a number{unit_text}")
        try:
            value = float(value)
        except OverflowError:       # an integer literal beyond the float range
            value = math.inf if value > 0 else -math.inf
        if not math.isfinite(value):
            raise self.spec.error(f"{value} is not a finite number", self.path + where, f"a finite number{unit_text}")
        below = value <= min if (min is not None and strict_min) else (min is not None and value < min)
        if below or (max is not None and value > max):
            raise self.spec.error(f"{value:g} is out of range", self.path + where,
                                  _range_text(min, max, strict_min) + unit_text)
        return value


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _describe(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"the boolean {value}"
    if isinstance(value, str):
        return f"the string '{value[:40]}'"
    name = {"int": "integer", "float": "number", "list": "list", "dict": "mapping"}.get(type(value).__name__,
                                                                                   type(value).__name__)
    return f"a {name}"


def _shape_text(mat: np.ndarray) -> str:
    return f"{mat.shape[0]}x{mat.shape[1]}"


def _range_text(min, max, strict_min) -> str:
    low = None if min is None else (f"> {min:g}" if strict_min else f">= {min:g}")
    high = None if max is None else f"<= {max:g}"
    return "a value " + " and ".join(p for p in (low, high) if p)
