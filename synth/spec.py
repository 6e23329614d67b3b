"""YAML spec loading and typed, located access to its fields.

Specs are untrusted input.  The text is parsed with PyYAML's safe loader; aliases, custom
tags and duplicate keys are refused.  Every accessor of :class:`Section` either returns a
clean value (float arrays for matrices, radians for angles) or raises a :class:`SpecError`
naming the file, line, key path and expected form.  A section remembers which keys were
read so that :meth:`Section.finish` can refuse unknown ones.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import os
import re
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from synth.errors import SpecError

MAX_SPEC_BYTES = 1_000_000
#: Deepest nesting of mappings and lists a spec may have (the bundled specs use 6).
MAX_SPEC_DEPTH = 64
#: Largest side of a matrix written in the spec shorthand (a flat list of k numbers is k x k).
MAX_MATRIX_SIDE = 2_000
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: The default of an accessor whose key must be given.
REQUIRED = object()


class _SpecLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """PyYAML's safe loader (libyaml's C parser where PyYAML was built with it) that also reads
    exponent floats without a dot or an exponent sign (``1e-3``, ``1.0e6``) as numbers: YAML
    1.1 makes them strings, YAML 1.2 and users do not."""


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
    """Read and parse a spec file; see :func:`parse_spec`.

    Only a regular file is read (a FIFO or a device such as ``/dev/zero`` is refused without
    blocking), and never more than ``MAX_SPEC_BYTES`` + 1 bytes of it.
    """
    path = Path(path)
    raw = _spec_bytes(path)
    if raw.startswith(_HDF5_SIGNATURE):
        raise SpecError("is an HDF5 file (an artifact?), not a YAML spec", file=str(path),
                        expected="a spec.yaml; 'synth show' or 'synth verify' read artifacts")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"spec is not UTF-8 text (byte {exc.start})", file=str(path)) from None
    return parse_spec(text, str(path))


def _spec_bytes(path: Path) -> bytes:
    """At most ``MAX_SPEC_BYTES`` bytes of the regular file at ``path``; a SpecError otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise SpecError(f"cannot read spec: {exc.strerror}", file=str(path)) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            what = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file (a device, FIFO or socket)"
            raise SpecError(f"cannot read spec: {what}", file=str(path), expected="a spec file")
        raw = os.read(fd, MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read spec: {exc.strerror}", file=str(path)) from None
    finally:
        os.close(fd)
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(f"spec is {max(info.st_size, len(raw))} bytes, more than the {MAX_SPEC_BYTES} allowed",
                        file=str(path))
    return raw


def parse_spec(text: str, file: str = "<spec>") -> Spec:
    """Parse spec text into a :class:`Spec` whose top level is a mapping with a ``kind``.

    Nesting deeper than ``MAX_SPEC_DEPTH``, anchors and aliases, duplicate and non-string
    keys, and integers beyond the float range are refused.
    """
    try:
        _refuse_deep_nesting(text, file)
        _refuse_anchors(text, file)
        loader = _SpecLoader(text)
        try:
            node = loader.get_single_node()
            lines: dict = {}
            _index_lines(node, (), lines, file)
            data = None if node is None else loader.construct_document(node)
        finally:
            loader.dispose()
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
    spec = Spec(file, text, data, lines)
    _refuse_huge_integers(spec, data, ())
    return spec


def _refuse_deep_nesting(text: str, file: str) -> None:
    """Refuse text nested deeper than ``MAX_SPEC_DEPTH`` before any YAML parser sees it.

    A cheap over-estimate per line: the open indentation levels, the compact ``- `` / ``? ``
    indicators that start the line, and the flow brackets still open (outside comments and
    quoted scalars).  Deep nesting costs a YAML parser time and recursion, never a spec.
    """
    indents, flow = [0], 0
    for number, line in enumerate(text.splitlines(), 1):
        body = line.lstrip(" ")
        if not body or body.startswith("#"):
            continue
        indent = len(line) - len(body)
        while indents[-1] > indent:
            indents.pop()
        if indent > indents[-1]:
            indents.append(indent)
        flow, deepest = _flow_depths(body, flow)
        compact = len(re.match(r"(?:[-?](?: +|$))*", body).group(0).split())
        if len(indents) + compact + deepest > MAX_SPEC_DEPTH:
            raise SpecError(f"nesting deeper than {MAX_SPEC_DEPTH} levels", file=file, line=number,
                            expected=f"mappings and lists nested at most {MAX_SPEC_DEPTH} deep")


def _flow_depths(body: str, depth: int) -> tuple[int, int]:
    """The flow-bracket depth after ``body`` and the deepest within it, starting from ``depth``;
    a quote opens a quoted scalar only where a token starts, and it ends with its line."""
    deepest, quote, previous = depth, None, " "
    for char in body:
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"" and previous in " \t[{,:":
            quote = char
        elif char == "#" and previous in " \t":
            break
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth = max(depth - 1, 0)
        previous = char
    return depth, deepest


def _refuse_anchors(text: str, file: str) -> None:
    """Refuse anchors and aliases before composing: they are never needed in a spec, and
    nested aliases expand exponentially (a "billion laughs" document)."""
    for event in yaml.parse(text, Loader=_SpecLoader):
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
            raise SpecError("YAML aliases and anchors are not allowed in specs", file=file,
                            line=event.start_mark.line + 1)


def _refuse_huge_integers(spec: Spec, value, path: tuple) -> None:
    """Refuse integers beyond the float range: no spec number needs one, and every reader
    that converts it to float would overflow."""
    if isinstance(value, (dict, list)):
        for key, item in (value.items() if isinstance(value, dict) else enumerate(value)):
            _refuse_huge_integers(spec, item, path + (key,))
    elif _is_number(value) and isinstance(value, int) and abs(value) > sys.float_info.max:
        raise spec.error("an integer beyond the float range is not a finite number", path,
                         f"a finite number, of magnitude at most {sys.float_info.max:g}")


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
        self._read: set = set()         # keys an accessor read
        self._asked: set = set()        # keys the schema asked about with has()

    # -- generic -----------------------------------------------------------------------
    def error(self, message: str, key: str | int | None = None, expected: str | None = None) -> SpecError:
        """A located error; a misspelled key here (an unknown key close to one the schema read
        or asked about and did not find) is reported instead, since it is the likely cause."""
        typo = self._misspelled()
        if typo is not None:
            return self._unknown_key_error(*typo)
        return self.spec.error(message, self.path + (() if key is None else (key,)), expected)

    def has(self, key: str) -> bool:
        self._asked.add(key)
        return key in self.value

    def raw(self, key: str, default: Any = REQUIRED) -> Any:
        self._read.add(key)
        if key not in self.value or self.value[key] is None:
            if default is REQUIRED:
                raise self.error(f"missing required key '{key}'", key)
            return default
        return self.value[key]

    def section(self, key: str, *, optional: bool = False) -> "Section":
        """The mapping under ``key``; an absent optional section reads as empty (all defaults)."""
        value = self.raw(key, {} if optional else REQUIRED)
        return Section(self.spec, self.path + (key,), value)

    def finish(self, also_allowed: Iterable[str] = ()) -> None:
        """Refuse keys that no accessor read (typos, unsupported options), naming the closest
        valid key."""
        self._read |= set(also_allowed)
        unknown = sorted(set(self.value) - self._read, key=str)
        if unknown:
            raise self._unknown_key_error(unknown[0], _closest(unknown[0], self._read))

    def _misspelled(self) -> tuple | None:
        """(unknown key, the absent known key it is closest to), if a key looks misspelled."""
        known = self._read | self._asked
        absent = [k for k in known if k not in self.value]
        for key in sorted(set(self.value) - known, key=str):
            match = _closest(key, absent)
            if match is not None:
                return key, match
        return None

    def _unknown_key_error(self, key, match: str | None) -> SpecError:
        hint = f" (did you mean '{match}'?)" if match is not None else ""
        allowed = sorted(self._read)
        return self.spec.error(f"unknown key '{key}'{hint}", self.path + (key,),
                               "one of: " + ", ".join(allowed) if allowed else "no keys here")

    # -- scalars -----------------------------------------------------------------------
    def number(self, key: str, default: Any = REQUIRED, *, min: float | None = None,
               max: float | None = None, strict_min: bool = False, unit: str = "") -> float:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        return self._check_number(value, key, min, max, strict_min, unit)

    def integer(self, key: str, default: Any = REQUIRED, *, min: int | None = None,
                max: int | None = None) -> int:
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"expected an integer, got {_describe(value)}", key, "an integer")
        if (min is not None and value < min) or (max is not None and value > max):
            raise self.error(f"{value} is out of range", key, _range_text(min, max, False))
        return value

    def string(self, key: str, default: Any = REQUIRED, *, choices: Iterable[str] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {_describe(value)}", key, "a string")
        if choices is not None and value not in choices:
            raise self.error(f"'{value}' is not a valid choice", key, "one of: " + ", ".join(choices))
        return value

    def boolean(self, key: str, default: Any = REQUIRED) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(f"expected true or false, got {_describe(value)}", key, "true or false")
        return value

    # -- arrays --------------------------------------------------------------------------
    def vector(self, key: str, length: int | None = None, default: Any = REQUIRED, *,
               degrees: bool = False, min: float | None = None, strict_min: bool = False,
               unit: str = "") -> np.ndarray:
        """A vector; a scalar is broadcast to ``length``. ``degrees`` converts to radians."""
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        if _is_number(value) and length is not None:
            value = [value] * length
        if not isinstance(value, list) or not value:
            raise self.error(f"expected a list of numbers, got {_describe(value)}", key,
                             f"a list of {length or 'n'} numbers")
        if length is not None and len(value) != length:
            raise self.error(f"expected {length} entries, got {len(value)}", key, f"{length} numbers")
        out = np.array([self._check_number(v, (key, i), min, None, strict_min, unit)
                        for i, v in enumerate(value)])
        return np.deg2rad(out) if degrees else out

    def matrix(self, key: str, shape: tuple[int | None, int | None] = (None, None),
               default: Any = REQUIRED) -> np.ndarray:
        """A matrix in the spec shorthand: scalar s → s·I, flat list → diagonal, list of lists → full.

        ``shape`` gives the expected (rows, cols); ``None`` leaves a dimension free.  The
        scalar shorthand needs a known square size.
        """
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
            return value
        return self._matrix_value(value, (key,), shape, "")

    def matrices(self, key: str, count: int | None = None,
                 shape: tuple[int | None, int | None] = (None, None), default: Any = REQUIRED) -> np.ndarray:
        """A stack of matrices, one per Markov state (Sect. 6.2): an (N, r, c) float array.

        The value is a list of N matrices, each in the shorthand of :meth:`matrix`; all have
        the same shape.  A scalar entry takes its square size from ``shape`` or, failing
        that, from the stack's other entries.  ``count`` enforces N.  Errors name the
        offending entry (``A[2]``) and its line.
        """
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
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
                          default: Any = REQUIRED) -> np.ndarray:
        """A transition probability matrix P (Sect. 6.2): square, p_ij in [0, 1], rows summing to 1.

        Given in the shorthand of :meth:`matrix`; a row whose sum is off 1 by more than ``tol``
        is refused naming the row (0-based, as in the key path), a negative entry naming row
        and column.
        """
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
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
                    default: Any = REQUIRED) -> np.ndarray:
        """A transition rate matrix Λ (Sect. 6.5): λ_ij >= 0 for i != j and every row summing to 0.

        A row passes when |Σ_j λ_ij| <= ``tol`` · Σ_j |λ_ij| (relative to the row's magnitude,
        so an absorbing state's zero row passes).  Errors name the row (0-based, as in the
        key path), a negative off-diagonal rate its row and column.
        """
        value = self.raw(key, default)
        if value is default and default is not REQUIRED:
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
        value = self.raw(key, [] if optional else REQUIRED)
        expected = f"a list of {'at least ' + str(min_count) + ' ' if min_count else ''}mappings"
        if not isinstance(value, list):
            raise self.error(f"expected a list of mappings, got {_describe(value)}", key, expected)
        if len(value) < min_count:
            raise self.error(f"expected at least {min_count} entries, got {len(value)}", key, expected)
        return [Section(self.spec, self.path + (key, i), item) for i, item in enumerate(value)]

    # -- helpers -----------------------------------------------------------------------
    def _matrix_value(self, value, where: tuple, shape, label: str) -> np.ndarray:
        """The matrix shorthand of ``value`` found at ``where``; ``label`` prefixes messages.

        The shape is checked against ``shape`` and ``MAX_MATRIX_SIDE`` before the matrix is
        built (a flat list of k numbers would otherwise allocate k x k).
        """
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
        if not any(isinstance(v, list) for v in value):
            self._check_matrix_shape((len(value), len(value)), shape, at, label, expected)
            return np.diag([self._matrix_entry(v, where + (i,), f"{label}entry [{i}]") for i, v in enumerate(value)])
        for i, row in enumerate(value):
            if not isinstance(row, list):
                problem = "mixes numbers and rows" if _is_number(row) else f"row {i} is {_describe(row)}, not a list"
                raise self.spec.error(f"{label}{problem}", at + (i,), expected)
        width = len(value[0])
        if width == 0 or any(len(r) != width for r in value):
            raise self.spec.error(f"{label}rows have different lengths", at, expected)
        self._check_matrix_shape((len(value), width), shape, at, label, expected)
        return np.array([[self._matrix_entry(v, where + (i, j), f"{label}entry [{i}][{j}]")
                          for j, v in enumerate(r)] for i, r in enumerate(value)])

    def _check_matrix_shape(self, got: tuple[int, int], shape, at: tuple, label: str, expected: str) -> None:
        if any(want is not None and n != want for n, want in zip(got, shape)):
            raise self.spec.error(f"{label}has shape {got[0]}x{got[1]}", at, expected)
        if max(got) > MAX_MATRIX_SIDE:
            raise self.spec.error(f"{label}has shape {got[0]}x{got[1]}, larger than {MAX_MATRIX_SIDE} "
                                  f"on a side", at, expected)

    def _matrix_entry(self, value, where: tuple, name: str) -> float:
        """One matrix entry as a float; ``name`` ("entry [1][2]") locates it in messages."""
        if not _is_number(value):
            raise self.spec.error(f"{name} is {_describe(value)}, not a number", self.path + where, "a number")
        return self._check_number(value, where, None, None, False, "")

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


def _closest(key, candidates: Iterable) -> str | None:
    """The candidate key ``key`` most likely misspells, if one is close (difflib's ratio >= 0.7)."""
    if not isinstance(key, str):
        return None
    found = difflib.get_close_matches(key, sorted(c for c in candidates if isinstance(c, str)), n=1, cutoff=0.7)
    return found[0] if found else None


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
