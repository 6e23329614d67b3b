"""The spec loader (synth.spec), the ``robot:`` field, and a fuzz of the hinf/h2 schema reader.

Expected values are written by hand from DESIGN.md ("Specs"): a scalar matrix is s·I, a flat
list a diagonal, a list of lists the full matrix; angles are degrees in specs and radians
inside; unknown keys are refused; every error names the file, line, key path and expected form.
"""

from __future__ import annotations

import copy
import math
import random
import re

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from synth.errors import SpecError, SynthesisError
from synth.robot_spec import read_robot
from synth.spec import MAX_SPEC_BYTES, Spec, load_spec, parse_spec

FILE = "test.yaml"
# Extreme numbers overflow inside the plant builders before being refused: expected, not news.
_QUIET = pytest.mark.filterwarnings("ignore::RuntimeWarning")


def spec(text: str):
    return parse_spec(text, FILE)


def refused(text: str, match: str | None = None) -> SpecError:
    with pytest.raises(SpecError) as info:
        spec(text)
    err = info.value
    assert err.file == FILE
    if match is not None:
        assert match in str(err), str(err)
    return err


# -- matrix shorthand ---------------------------------------------------------------------

def test_scalar_matrix_is_scaled_identity():
    root = spec("m: 2.5\n").root
    np.testing.assert_array_equal(root.matrix("m", (3, 3)), [[2.5, 0, 0], [0, 2.5, 0], [0, 0, 2.5]])
    np.testing.assert_array_equal(spec("m: 4\n").root.matrix("m", (2, None)), [[4, 0], [0, 4]])
    np.testing.assert_array_equal(spec("m: -1\n").root.matrix("m", (None, 1)), [[-1.0]])


def test_flat_list_matrix_is_diagonal():
    got = spec("m: [20, 30, 55]\n").root.matrix("m", (3, 3))
    np.testing.assert_array_equal(got, [[20, 0, 0], [0, 30, 0], [0, 0, 55]])
    assert got.dtype == np.float64
    np.testing.assert_array_equal(spec("m: [7]\n").root.matrix("m"), [[7.0]])


def test_list_of_lists_is_the_full_matrix():
    got = spec("m:\n  - [1, 2, 3]\n  - [4, 5, 6.5]\n").root.matrix("m", (2, 3))
    np.testing.assert_array_equal(got, [[1, 2, 3], [4, 5, 6.5]])
    assert got.dtype == np.float64
    np.testing.assert_array_equal(spec("m: [[0, 1]]\n").root.matrix("m"), [[0.0, 1.0]])


def test_matrix_default_is_returned_unchanged():
    assert spec("x: 1\n").root.matrix("m", (2, 2), None) is None


@pytest.mark.parametrize("text, shape, match", [
    ("m: 2\n", (None, None), "known square size"),
    ("m: 2\n", (2, 3), "known square size"),
    ("m: [1, 2, 3]\n", (2, 2), "has shape 3x3"),
    ("m: [[1, 2], [3, 4]]\n", (2, 3), "has shape 2x2"),
    ("m: [[1, 2], [3, 4]]\n", (3, None), "has shape 2x2"),
    ("m: [[1, 2], [3]]\n", (None, None), "rows have different lengths"),
    ("m: [[], []]\n", (None, None), "rows have different lengths"),
    ("m: [1, [2, 3]]\n", (None, None), "mixes numbers and rows"),
    ("m: []\n", (None, None), "expected a matrix"),
    ("m: {a: 1}\n", (None, None), "expected a matrix"),
    ("m: eye\n", (2, 2), "expected a matrix"),
    ("m: [[1, [2]]]\n", (None, None), "expected a number"),
    ("m: [[1, true]]\n", (None, None), "expected a number"),
    ("m: [1, .nan]\n", (None, None), "not a finite number"),
    ("m: [[1, -.inf]]\n", (None, None), "not a finite number"),
])
def test_matrix_shape_errors(text, shape, match):
    with pytest.raises(SpecError, match=match) as info:
        spec(text).root.matrix("m", shape)
    err = info.value
    assert err.file == FILE and err.line == 1 and err.path.startswith("m")
    assert err.expected


def test_matrix_entry_error_names_row_and_column():
    text = ("kind: hinf\n"
            "plant:\n"
            "  A:\n"
            "    - [1, 2]\n"
            "    - [3, four]\n")
    with pytest.raises(SpecError, match="expected a number") as info:
        spec(text).root.section("plant").matrix("A", (2, 2))
    assert info.value.path == "plant.A.1.1"
    assert info.value.line == 5


# -- stacks of matrices (one per Markov state) -------------------------------------------

STACK = """\
kind: mjls_h2
plant:
  A:
    - [[1, 2], [3, 4]]
    - [5, 6]
    - 7
"""


def test_matrices_stack_each_entry_in_the_shorthand():
    got = spec(STACK).root.section("plant").matrices("A", count=3)
    assert got.shape == (3, 2, 2) and got.dtype == np.float64
    np.testing.assert_array_equal(got, [[[1, 2], [3, 4]], [[5, 0], [0, 6]], [[7, 0], [0, 7]]])
    np.testing.assert_array_equal(spec("B: [2, 3]\n").root.matrices("B", shape=(1, 1)), [[[2.0]], [[3.0]]])
    np.testing.assert_array_equal(spec("B: [[[1, 0]], [[0, 1]]]\n").root.matrices("B", 2, (1, 2)),
                                  [[[1, 0]], [[0, 1]]])
    assert spec("x: 1\n").root.matrices("B", default=None) is None


def test_matrices_a_scalar_before_the_entry_that_fixes_the_size():
    got = spec("A: [0, [[1, 2], [3, 4]]]\n").root.matrices("A")
    np.testing.assert_array_equal(got, [[[0, 0], [0, 0]], [[1, 2], [3, 4]]])


@pytest.mark.parametrize("text, count, shape, line, path, match", [
    (STACK, 2, (None, None), 4, "plant.A", "expected 2 matrices, got 3"),
    (STACK, 4, (None, None), 4, "plant.A", "expected 4 matrices, got 3"),
    (STACK.replace("[5, 6]", "[5, 6, 8]"), None, (None, None), 5, "plant.A.1", "A[1]: has shape 3x3"),
    (STACK.replace("- 7", "- [[7, 8]]"), None, (None, None), 6, "plant.A.2", "A[2]: has shape 1x2"),
    (STACK, None, (3, 3), 4, "plant.A.0", "A[0]: has shape 2x2"),
    (STACK.replace("- 7", "- seven"), None, (None, None), 6, "plant.A.2", "A[2]: expected a matrix"),
    (STACK.replace("- 7", "- [[1, 2], [3]]"), None, (None, None), 6, "plant.A.2", "A[2]: rows have different"),
    (STACK.replace("[5, 6]", "[5, .nan]"), None, (None, None), 5, "plant.A.1.1", "not a finite number"),
    (STACK.replace("[3, 4]", "[3, -.inf]"), None, (None, None), 4, "plant.A.0.1.1", "not a finite number"),
    (STACK.replace("[5, 6]", "[5, 1e400]"), None, (None, None), 5, "plant.A.1.1", "not a finite number"),
    ("plant:\n  A: [1, 2]\n", None, (None, None), 2, "plant.A.0", "A[0]: a scalar needs a known square size"),
    ("plant:\n  A: []\n", None, (None, None), 2, "plant.A", "expected a list of matrices"),
    ("plant:\n  A: 3\n", None, (2, 2), 2, "plant.A", "expected a list of matrices"),
])
def test_matrices_errors(text, count, shape, line, path, match):
    with pytest.raises(SpecError, match=re.escape(match)) as info:
        spec(text).root.section("plant").matrices("A", count, shape)
    err = info.value
    assert (err.file, err.line, err.path) == (FILE, line, path)
    assert err.expected


# -- transition probability and rate matrices --------------------------------------------

def test_stochastic_matrix():
    P = spec("P:\n  - [0.9, 0.1, 0]\n  - [0.25, 0.5, 0.25]\n  - [0, 0, 1]\n").root.stochastic_matrix("P", 3)
    np.testing.assert_array_equal(P, [[0.9, 0.1, 0], [0.25, 0.5, 0.25], [0, 0, 1]])
    np.testing.assert_array_equal(spec("P: 1\n").root.stochastic_matrix("P", 1), [[1.0]])
    np.testing.assert_array_equal(spec("P: [1, 1]\n").root.stochastic_matrix("P"), np.eye(2))
    # rows off 1 by rounding only (1/3 written to 16 digits) pass the default tol
    third = "0.3333333333333333"
    spec(f"P: [[{third}, {third}, {third}], [0, 1, 0], [1, 0, 0]]\n").root.stochastic_matrix("P")
    spec("P: [[0.5, 0.49], [0, 1]]\n").root.stochastic_matrix("P", tol=0.02)


@pytest.mark.parametrize("text, size, line, path, match", [
    ("P:\n  - [0.9, 0.1]\n  - [0.03, 0.94]\n", None, 3, "P.1", "P row 1 sums to 0.97"),
    ("P:\n  - [0.9, 0.2]\n  - [0.5, 0.5]\n", 2, 2, "P.0", "P row 0 sums to 1.1"),
    ("P:\n  - [1.1, -0.1]\n  - [0.5, 0.5]\n", None, 2, "P.0.1", "P[0][1] = -0.1 is negative"),
    ("P:\n  - [0.5, 0.5]\n  - [-0.5, 1.5]\n", None, 3, "P.1.0", "P[1][0] = -0.5 is negative"),
    ("P: [[0.5, 0.5], [1.5, 0]]\n", None, 1, "P.1.0", "P[1][0] = 1.5 exceeds 1"),
    ("P: [[0.5, 0.5], [0.5, 0.5]]\n", 3, 1, "P", "has shape 2x2"),
    ("P: [[0.5, 0.5]]\n", None, 1, "P", "is 1x2, not square"),
    ("P: [[0.5, .nan], [0.5, 0.5]]\n", None, 1, "P.0.1", "not a finite number"),
    ("P: [[0.5, 0.5], [0.5, .inf]]\n", None, 1, "P.1.1", "not a finite number"),
    ("P: 0.5\n", 1, 1, "P.0", "P row 0 sums to 0.5"),
    ("P: 1\n", None, 1, "P", "known square size"),
    ("P: [[0.5, half], [0.5, 0.5]]\n", None, 1, "P.0.1", "expected a number"),
])
def test_stochastic_matrix_errors(text, size, line, path, match):
    with pytest.raises(SpecError, match=re.escape(match)) as info:
        spec(text).root.stochastic_matrix("P", size)
    err = info.value
    assert (err.file, err.line, err.path) == (FILE, line, path)
    assert err.expected


def test_rate_matrix():
    text = "Lambda:\n  - [-3, 1, 2]\n  - [0.5, -0.5, 0]\n  - [0, 0, 0]\n"
    got = spec(text).root.rate_matrix("Lambda", 3)
    np.testing.assert_array_equal(got, [[-3, 1, 2], [0.5, -0.5, 0], [0, 0, 0]])
    np.testing.assert_array_equal(spec("L: 0\n").root.rate_matrix("L", 2), np.zeros((2, 2)))
    # the tolerance is relative to the row: large rates with a rounding-size residual pass
    spec("L: [[-3.0e9, 1.0e9, 2.0000000001e9], [1, -1, 0], [0, 0, 0]]\n").root.rate_matrix("L")
    with pytest.raises(SpecError, match="L row 0 sums to"):
        spec("L: [[-3.0e-9, 1.0e-9, 2.1e-9], [1, -1, 0], [0, 0, 0]]\n").root.rate_matrix("L")


@pytest.mark.parametrize("text, size, line, path, match", [
    ("L:\n  - [-1, 1]\n  - [2, -1.5]\n", None, 3, "L.1", "L row 1 sums to 0.5, not 0"),
    ("L:\n  - [-1, 1.001]\n  - [2, -2]\n", None, 2, "L.0", "L row 0 sums to 0.001"),
    ("L:\n  - [1, -1]\n  - [2, -2]\n", None, 2, "L.0.1", "L[0][1] = -1 is a negative off-diagonal rate"),
    ("L: [[-1, 1], [1, -1]]\n", 3, 1, "L", "has shape 2x2"),
    ("L: [[-1, 1]]\n", None, 1, "L", "is 1x2, not square"),
    ("L: [1, -1]\n", None, 1, "L.0", "L row 0 sums to 1"),
    ("L: [[-1, 1], [.nan, 0]]\n", None, 1, "L.1.0", "not a finite number"),
    ("L: [[-1, 1], [-.inf, 0]]\n", None, 1, "L.1.0", "not a finite number"),
    ("L: {a: 1}\n", None, 1, "L", "expected a matrix"),
])
def test_rate_matrix_errors(text, size, line, path, match):
    with pytest.raises(SpecError, match=re.escape(match)) as info:
        spec(text).root.rate_matrix("L", size)
    err = info.value
    assert (err.file, err.line, err.path) == (FILE, line, path)
    assert err.expected


# -- lists of mappings --------------------------------------------------------------------

CASES = """\
kind: scenario
cases:
  - name: nominal
  - name: faulty
    faults:
      - {joint: 1, time: 2.0}
      - joint: 2
        time: soon
"""


def test_sections_are_located_sections():
    cases = spec(CASES).root.sections("cases", min_count=2)
    assert [c.path for c in cases] == [("cases", 0), ("cases", 1)]
    assert [c.string("name") for c in cases] == ["nominal", "faulty"]
    assert cases[0].sections("faults", optional=True) == []
    faults = cases[1].sections("faults")
    assert faults[0].number("time") == 2.0 and faults[0].integer("joint") == 1
    with pytest.raises(SpecError, match="expected a number") as info:
        faults[1].number("time")
    err = info.value
    assert (err.file, err.line, err.path) == (FILE, 8, "cases.1.faults.1.time")
    for c in cases:
        c.finish(also_allowed=("faults",))
    with pytest.raises(SpecError, match="unknown key 'joint'") as info:
        faults[1].finish()
    assert (info.value.line, info.value.path) == (7, "cases.1.faults.1.joint")
    assert spec("cases: []\n").root.sections("cases") == []


@pytest.mark.parametrize("text, min_count, line, path, match", [
    (CASES, 3, 3, "cases", "expected at least 3 entries, got 2"),
    ("cases: []\n", 1, 1, "cases", "expected at least 1 entries, got 0"),
    ("kind: x\n", 0, 1, "cases", "missing required key 'cases'"),
    ("cases: {name: a}\n", 0, 1, "cases", "expected a list of mappings"),
    ("cases: 3\n", 0, 1, "cases", "expected a list of mappings"),
    ("cases:\n  - {name: a}\n  - 3\n", 0, 3, "cases.1", "expected a mapping, got a integer"),
    ("cases:\n  - {name: a}\n  - [1]\n", 0, 3, "cases.1", "expected a mapping, got a list"),
])
def test_sections_errors(text, min_count, line, path, match):
    with pytest.raises(SpecError, match=re.escape(match)) as info:
        spec(text).root.sections("cases", min_count=min_count)
    err = info.value
    assert err.file == FILE and err.path == path
    assert err.line == line


# -- vectors, numbers, degrees ------------------------------------------------------------

def test_vector_degrees_become_radians():
    root = spec("q: [0, 90, -180, 45]\nr: 30\n").root
    np.testing.assert_allclose(root.vector("q", 4, degrees=True), [0, math.pi / 2, -math.pi, math.pi / 4],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(root.vector("r", 3, degrees=True), [math.pi / 6] * 3, rtol=0, atol=1e-15)


def test_vector_without_degrees_is_unchanged():
    root = spec("q: [0, 90, -180]\n").root
    np.testing.assert_array_equal(root.vector("q", 3), [0.0, 90.0, -180.0])


@pytest.mark.parametrize("text, length, match", [
    ("q: [1, 2]\n", 3, "expected 3 entries, got 2"),
    ("q: []\n", None, "expected a list of numbers"),
    ("q: 5\n", None, "expected a list of numbers"),
    ("q: [1, x]\n", None, "expected a number"),
    ("q: [1, .inf]\n", None, "not a finite number"),
    ("q: [1, -2]\n", 2, "out of range"),
])
def test_vector_errors(text, length, match):
    with pytest.raises(SpecError, match=match) as info:
        spec(text).root.vector("q", length, min=0.0)
    assert info.value.line == 1 and info.value.path.startswith("q")


@pytest.mark.parametrize("literal", [".nan", ".NaN", ".inf", "-.inf", "+.INF", "1.0e400", "1e400", "-2.5e+999",
                                     "1" + "0" * 400, "-" + "9" * 400])
def test_non_finite_numbers_are_refused(literal):
    with pytest.raises(SpecError, match="not a finite number") as info:
        spec(f"x: {literal}\n").root.number("x")
    assert info.value.path == "x" and "finite" in info.value.expected


@pytest.mark.parametrize("literal, value", [("1e-3", 1e-3), ("1.0e6", 1e6), ("-2E+5", -2e5), ("1.0e-5", 1e-5),
                                            (".5e1", 5.0), ("7", 7.0), ("0x10", 16.0), ("1_000", 1000.0)])
def test_number_literals(literal, value):
    """Exponent floats without a dot or sign are numbers (YAML 1.1 alone would read strings)."""
    assert spec(f"x: {literal}\n").root.number("x") == value


def test_design_explicit_gamma_defaults_are_numbers():
    g = spec("gamma: {min: 0.0, max: 1.0e6, rtol: 1.0e-2}\n").root.section("gamma")
    assert (g.number("min"), g.number("max"), g.number("rtol")) == (0.0, 1.0e6, 1.0e-2)


@pytest.mark.parametrize("value, match", [("true", "expected a number"), ("'3'", "expected a number"),
                                          ("[1]", "expected a number"), ("2001-01-01", "expected a number")])
def test_number_type_errors(value, match):
    with pytest.raises(SpecError, match=match):
        spec(f"x: {value}\n").root.number("x")


def test_number_ranges():
    root = spec("a: 0\nb: 0\nc: 5\n").root
    assert root.number("a", min=0.0) == 0.0
    with pytest.raises(SpecError, match="out of range") as info:
        root.number("b", min=0.0, strict_min=True)
    assert "> 0" in info.value.expected
    with pytest.raises(SpecError, match="out of range") as info:
        root.number("c", max=4.0, unit="s")
    assert "<= 4" in info.value.expected and "s" in info.value.expected


def test_integer_string_boolean():
    root = spec("i: 3\nf: 3.0\nb: true\ns: hinf\nt: 1\n").root
    assert root.integer("i", min=1, max=3) == 3
    with pytest.raises(SpecError, match="expected an integer"):
        root.integer("f")
    with pytest.raises(SpecError, match="expected an integer"):
        root.integer("b")
    assert root.boolean("b") is True
    with pytest.raises(SpecError, match="expected true or false"):
        root.boolean("t")
    assert root.string("s", choices=("hinf", "h2")) == "hinf"
    with pytest.raises(SpecError, match="not a valid choice") as info:
        spec("s: lqr\n").root.string("s", choices=("hinf", "h2"))
    assert "hinf" in info.value.expected and "h2" in info.value.expected
    with pytest.raises(SpecError, match="out of range"):
        spec("i: 4\n").root.integer("i", min=1, max=3)


def test_missing_required_key():
    with pytest.raises(SpecError, match="missing required key 'gamma'") as info:
        spec("kind: hinf\n").root.number("gamma")
    assert info.value.path == "gamma"
    assert spec("kind: hinf\n").root.number("gamma", 2.0) == 2.0
    assert spec("gamma: null\n").root.number("gamma", 2.0) == 2.0


# -- unknown keys -------------------------------------------------------------------------

def test_finish_refuses_an_unknown_key_naming_it_and_the_allowed_ones():
    text = ("kind: hinf\n"
            "gamma:\n"
            "  min: 0.1\n"
            "  max: 10\n"
            "  rtoll: 0.01\n")
    g = spec(text).root.section("gamma")
    g.number("min")
    g.number("max")
    g.number("rtol", 0.01)
    with pytest.raises(SpecError) as info:
        g.finish()
    err = info.value
    assert "unknown key 'rtoll'" in err.message
    assert err.path == "gamma.rtoll" and err.line == 5
    assert err.expected == "one of: max, min, rtol"
    assert str(err) == ("test.yaml:5 at 'gamma.rtoll': unknown key 'rtoll' (did you mean 'rtol'?) "
                        "(expected one of: max, min, rtol)")


def test_finish_accepts_read_and_also_allowed_keys():
    s = spec("a: 1\nb: 2\nnote: x\n").root
    s.number("a")
    s.number("b")
    s.finish(also_allowed=("note",))


def test_finish_with_nothing_read():
    s = spec("a: 1\n").root
    with pytest.raises(SpecError, match="unknown key 'a'") as info:
        s.finish()
    assert info.value.expected == "no keys here"


def test_optional_section_absent_reads_as_defaults():
    s = spec("kind: hinf\n").root.section("controller", optional=True)
    assert s.number("dt", 1e-3) == 1e-3
    s.finish()


def test_section_must_be_a_mapping():
    with pytest.raises(SpecError, match="expected a mapping") as info:
        spec("kind: hinf\ngamma: [1, 2]\n").root.section("gamma")
    assert info.value.path == "gamma" and info.value.line == 2


# -- located errors -----------------------------------------------------------------------

NESTED = """\
# a comment line
kind: hinf
name: located
outer:
  inner:
    deep:
      value: abc
      fine: 1
    other: 2
  list:
    - 1
    - 2
    - {k: oops}
  flow: {a: 1, b: [1, 2, x]}
"""


def test_error_line_of_a_deeply_nested_value():
    with pytest.raises(SpecError) as info:
        spec(NESTED).root.section("outer").section("inner").section("deep").number("value")
    err = info.value
    assert (err.file, err.line, err.path) == (FILE, 7, "outer.inner.deep.value")
    assert str(err).startswith("test.yaml:7 at 'outer.inner.deep.value': expected a number")


def test_error_line_of_an_unknown_nested_key():
    inner = spec(NESTED).root.section("outer").section("inner")
    inner.section("deep")
    with pytest.raises(SpecError) as info:
        inner.finish()
    assert (info.value.line, info.value.path) == (9, "outer.inner.other")


def test_error_line_of_a_list_item():
    with pytest.raises(SpecError) as info:
        spec(NESTED).root.section("outer").vector("list")
    assert (info.value.line, info.value.path) == (13, "outer.list.2")


def test_error_line_inside_flow_style():
    flow = spec(NESTED).root.section("outer").section("flow")
    with pytest.raises(SpecError) as info:
        flow.vector("b")
    assert (info.value.line, info.value.path) == (14, "outer.flow.b.2")


def test_error_line_of_a_missing_key_is_its_mapping():
    with pytest.raises(SpecError) as info:
        spec(NESTED).root.section("outer").section("inner").section("deep").number("absent")
    assert info.value.path == "outer.inner.deep.absent"
    assert info.value.line in (6, 7)      # the 'deep:' key or the first line of its mapping


def test_load_spec_names_the_file(tmp_path):
    path = tmp_path / "my_spec.yaml"
    path.write_text(NESTED, encoding="utf-8")
    loaded = load_spec(path)
    assert loaded.file == str(path)
    with pytest.raises(SpecError) as info:
        loaded.root.section("outer").section("inner").section("deep").number("value")
    assert info.value.file == str(path)
    assert str(info.value).startswith(f"{path}:7 at 'outer.inner.deep.value'")


def test_spec_keeps_its_text_and_hash():
    import hashlib
    s = spec(NESTED)
    assert s.text == NESTED
    assert s.sha256 == hashlib.sha256(NESTED.encode("utf-8")).hexdigest()


# -- refused YAML -------------------------------------------------------------------------

def test_anchors_and_aliases_are_refused():
    err = refused("kind: hinf\na: &x [1, 2]\nb: *x\n", "aliases and anchors")
    assert err.line == 2                  # where the anchored node is
    err = refused("kind: hinf\na: 1\nb:\n  c: &y {d: 2}\n  e: *y\n", "aliases and anchors")
    assert err.line == 4


def test_a_lone_anchor_is_refused_too():
    err = refused("kind: hinf\nname: x\na: &unused 1\n", "aliases and anchors")
    assert err.line == 3


def test_alias_bomb_is_refused():
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [*a{i-1}, *a{i-1}, *a{i-1}, *a{i-1}, *a{i-1}, *a{i-1}, *a{i-1}]"
              for i in range(1, 9)]
    refused("\n".join(lines) + "\n", "aliases")


def test_merge_keys_are_refused():
    refused("base: {a: 1}\n<<: {a: 1}\nb: 2\n")


def test_duplicate_keys_are_refused_with_the_second_line():
    err = refused("kind: hinf\ngamma:\n  min: 1\n  max: 2\n  min: 3\n", "duplicate key 'min'")
    assert err.line == 5 and err.path == "gamma"
    assert refused("kind: hinf\nkind: h2\n", "duplicate key 'kind'").line == 2


@pytest.mark.parametrize("text", ["1: a\n", "kind: hinf\ntrue: x\n", "null: x\n", "? [a, b]\n: c\n",
                                  "? {a: 1}\n: c\n", "kind: hinf\nsub: {2.5: x}\n", "3.0: y\n", "1e3: y\n"])
def test_non_string_keys_are_refused(text):
    refused(text, "keys must be plain strings")


@pytest.mark.parametrize("tagged", [
    '!!python/object/apply:os.system ["touch {marker}"]',
    '!!python/object/new:os.system ["touch {marker}"]',
    "!!python/name:os.system",
    '!!python/object/apply:subprocess.call [["touch", "{marker}"]]',
    "!custom 3",
    "!<tag:example.com,2000:thing> 3",
])
def test_custom_tags_are_refused_and_never_run(tmp_path, tagged):
    marker = tmp_path / "pwned"
    err = refused(f"kind: hinf\nname: x\nplant: {tagged.format(marker=marker)}\n")
    assert err.line == 3
    assert not marker.exists()


def test_multiple_documents_are_refused():
    refused("kind: hinf\n---\nkind: h2\n", "malformed YAML")


@pytest.mark.parametrize("text, line", [
    ("kind: hinf\nname: [1, 2\ngamma: 3\n", 3),
    ("kind: hinf\n  name: x\n", 2),
    ("kind: hinf\nname: 'open\n", 3),
    ("kind: hinf\n\tname: x\n", 2),
])
def test_malformed_yaml_gives_a_line(text, line):
    err = refused(text, "malformed YAML")
    assert err.line is not None and abs(err.line - line) <= 1


def test_deep_nesting_is_refused():
    refused("a: " + "[" * 800 + "]" * 800 + "\n")


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "null\n", "~\n", "- kind: hinf\n- 2\n",
                                  "hinf\n", "3\n", "'kind: hinf'\n", "[kind, hinf]\n", "true\n"])
def test_top_level_must_be_a_mapping(text):
    err = refused(text, "must be a mapping")
    assert err.line == 1


def test_non_utf8_bytes_are_refused(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("kind: hinf\nname: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(SpecError, match="not UTF-8") as info:
        load_spec(path)
    assert info.value.file == str(path)
    (tmp_path / "bom.yaml").write_bytes(b"\xff\xfekind: hinf\n")
    with pytest.raises(SpecError, match="not UTF-8"):
        load_spec(tmp_path / "bom.yaml")


@pytest.mark.parametrize("text", ["kind: hinf\nname: \x00\n", "kind: hinf\nname: \x07bell\n",
                                  "kind: hinf\nname: \ud800\n"])
def test_unprintable_characters_are_refused(text):
    refused(text)


def test_files_over_one_megabyte_are_refused(tmp_path):
    assert MAX_SPEC_BYTES == 1_000_000
    big = tmp_path / "big.yaml"
    big.write_bytes(b"kind: hinf\n# " + b"x" * (1_000_000 - 13) + b"\n")    # 1 000 001 bytes
    assert big.stat().st_size == 1_000_001
    with pytest.raises(SpecError, match="1000001 bytes, more than the 1000000 allowed") as info:
        load_spec(big)
    assert info.value.file == str(big)
    fine = tmp_path / "fine.yaml"
    fine.write_bytes(b"kind: hinf\n# " + b"x" * 100_000 + b"\n")
    assert load_spec(fine).data == {"kind": "hinf"}


def test_missing_file_is_a_spec_error(tmp_path):
    with pytest.raises(SpecError, match="cannot read spec") as info:
        load_spec(tmp_path / "absent.yaml")
    assert info.value.file == str(tmp_path / "absent.yaml")
    with pytest.raises(SpecError, match="cannot read spec"):
        load_spec(tmp_path)


# -- robot --------------------------------------------------------------------------------

UARM = {"masses": [0.850, 0.850, 0.625], "lengths": [0.203, 0.203, 0.203],
        "coms": [0.096, 0.096, 0.077], "inertias": [0.0075, 0.0075, 0.0060]}


def assert_uarm(arm, payload=0.0, friction=(0.0, 0.0, 0.0)):
    assert arm.n == 3
    for name, expected in UARM.items():
        np.testing.assert_allclose(getattr(arm, name), expected, rtol=0, atol=1e-15, err_msg=name)
    assert arm.gravity == 0.0 and arm.payload == payload
    np.testing.assert_allclose(arm.viscous_friction, friction, rtol=0, atol=1e-15)


def robot(text):
    return read_robot(spec(text).root)


def test_robot_preset_uarm():
    assert_uarm(robot("robot: uarm\n"))


def test_robot_preset_in_a_mapping_with_overrides():
    assert_uarm(robot("robot: {preset: uarm}\n"))
    assert_uarm(robot("robot:\n  preset: uarm\n  payload: 0.05\n  viscous_friction: 0.1\n"),
                payload=0.05, friction=(0.1, 0.1, 0.1))
    assert_uarm(robot("robot: {preset: uarm, viscous_friction: [0.1, 0.2, 0.3]}\n"),
                friction=(0.1, 0.2, 0.3))


def test_robot_explicit_links():
    arm = robot("robot:\n"
                "  links:\n"
                "    - {mass: 2.0, length: 0.5, com: 0.25, inertia: 0.04}\n"
                "    - {mass: 1.0, length: 0.4, com: 0.2, inertia: 0.013}\n"
                "  viscous_friction: [0.1, 0.2]\n"
                "  gravity: 9.81\n"
                "  payload: 0.3\n")
    assert arm.n == 2
    np.testing.assert_array_equal(arm.masses, [2.0, 1.0])
    np.testing.assert_array_equal(arm.lengths, [0.5, 0.4])
    np.testing.assert_array_equal(arm.coms, [0.25, 0.2])
    np.testing.assert_array_equal(arm.inertias, [0.04, 0.013])
    np.testing.assert_array_equal(arm.viscous_friction, [0.1, 0.2])
    assert arm.gravity == 9.81 and arm.payload == 0.3


def test_robot_explicit_links_defaults():
    arm = robot("robot: {links: [{mass: 1, length: 1, com: 0.5, inertia: 0.1}]}\n")
    assert arm.n == 1 and arm.gravity == 0.0 and arm.payload == 0.0
    np.testing.assert_array_equal(arm.viscous_friction, [0.0])


@pytest.mark.parametrize("text, path, match", [
    ("robot: puma\n", "robot", "not a valid choice"),
    ("robot: {preset: puma}\n", "robot.preset", "not a valid choice"),
    ("robot: 3\n", "robot", "expected a mapping"),
    ("robot: {}\n", "robot.links", "missing required key 'links'"),
    ("robot: {links: []}\n", "robot.links", "non-empty list"),
    ("robot: {links: [3]}\n", "robot.links.0", "expected a mapping"),
    ("robot: {links: [{mass: 1, length: 1, com: 0.5}]}\n", "robot.links.0.inertia", "missing required key"),
    ("robot: {links: [{mass: 1, length: 1, com: 0.5, inertia: 0.1, colour: red}]}\n",
     "robot.links.0.colour", "unknown key 'colour'"),
    ("robot: {links: [{mass: 0, length: 1, com: 0.5, inertia: 0.1}]}\n", "robot.links.0.mass", "out of range"),
    ("robot: {links: [{mass: 1, length: 1, com: 2, inertia: 0.1}]}\n", "robot", "coms must lie within"),
    ("robot: {preset: uarm, viscous_friction: [0.1, 0.2]}\n", "robot.viscous_friction", "expected 3 entries"),
    ("robot: {preset: uarm, payload: -1}\n", "robot.payload", "out of range"),
    ("robot: {preset: uarm, gravity: .nan}\n", "robot.gravity", "not a finite number"),
    ("robot: {preset: uarm, wheels: 4}\n", "robot.wheels", "unknown key 'wheels'"),
])
def test_robot_errors(text, path, match):
    with pytest.raises(SpecError, match=match) as info:
        robot(text)
    assert info.value.path == path
    assert info.value.line == 1


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(SpecError) as info:
        robot("kind: hinf\nrobot: puma\n")
    assert info.value.line == 2 and "uarm" in info.value.expected


# -- fuzz of the hinf/h2 schema reader ----------------------------------------------------

CH2_HINF = """\
# Chapter 2: computed torque plus linear H-infinity outer loop on the UARM (Tables 2.1-2.2).
kind: hinf
name: ch2_hinf
description: Computed torque + H-infinity outer loop, Sect. 2.4 (Tables 2.1 and 2.2)
robot: uarm
computed_torque:
  Kp: [20, 30, 55]          # 1/s^2, diagonal (Table 2.1, H-infinity row)
  Kd: [6, 8, 10.5]          # 1/s
  output_scale: 100         # y = 100 e, the scaling of the book's design
  performance_weight: {Ms: 2.2, wb: 0.44, eps: 1.0e-5}      # W_e, Eq. (2.10); wb in rad/s
  uncertainty_weight: {Mu: 100, wbc: 70, eps1: 1.0e-4}      # W_Delta, Eq. (2.11); wbc in rad/s
gamma: {min: 0.1, max: 150, rtol: 1.0e-2}
controller: {dt: 0.001}     # s, control period of the discrete realization
simulation:
  dt: 0.001                 # s, RK4 step of the plant
  duration: 5.0             # s
  index_horizon: 4.0        # s, t_r of Eqs. (2.23)-(2.24): all joints at their set-points
  reference: {q0: [0, 0, 0], qf: [-20, 30, -30], T: [4.0, 4.0, 4.0]}   # deg, deg, s
  mismatch:                 # the true arm differs from the controller's nominal model
    mass: 1.1
    inertia: 1.1
    viscous_friction: [0.05, 0.05, 0.05]   # N m s/rad, unmodelled by the controller
    payload: 0.05                          # kg at the tip, unmodelled
  cases:
    without_disturbance: {}
    with_disturbance:
      disturbance:              # Sect. 2.4.2
        shape: gaussian_sine
        amplitude: [0.02, -0.01, 0.005]   # N m
        omega: [10, 7.5, 5]               # rad/s
        t_mean: 2.0                       # s
        sigma: [0.6, 0.6, 0.6]            # s
"""

EXPLICIT = {
    "kind": "hinf", "name": "explicit",
    "plant": {"A": [[-1.0, 1.0], [0.0, -2.0]], "B": [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]],
              "C": [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
              "D": [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]], "nmeas": 1, "ncon": 1},
    "gamma": {"min": 0.0, "max": 1.0e6, "rtol": 1.0e-2},
    "controller": {"dt": 0.001},
}

VOCABULARY = ["kind", "name", "robot", "computed_torque", "plant", "gamma", "controller",
              "simulation", "Kp", "Kd", "output_scale", "performance_weight", "uncertainty_weight",
              "Ms", "wb", "eps", "Mu", "wbc", "eps1", "A", "B", "C", "D", "nmeas", "ncon", "min",
              "max", "rtol", "dt", "duration", "index_horizon", "reference", "q0", "qf", "T", "cases",
              "disturbance", "shape", "amplitude", "omega", "t_mean", "sigma", "mismatch", "mass",
              "inertia", "friction", "viscous_friction", "payload", "preset", "links", "length",
              "com", "gravity", "noise_std", "seed", "description", "uarm", "hinf", "h2",
              "gaussian_sine"]


def read_problem(spec_obj):
    from synth.kinds import KINDS                  # needs the solver modules importable
    kind = spec_obj.root.raw("kind")
    row = KINDS.get(kind, KINDS["hinf"]) if isinstance(kind, str) else KINDS["hinf"]
    return row.read_problem(spec_obj)


def test_the_reference_specs_read():
    problem = read_problem(spec(CH2_HINF))
    assert problem.kind == "hinf" and problem.gamma_range == (0.1, 150.0, 0.01)
    assert problem.plant.nmeas == 3 and problem.plant.ncon == 3
    assert problem.simulation is not None and len(problem.simulation.cases) == 2
    explicit = read_problem(spec(yaml.safe_dump(EXPLICIT)))
    np.testing.assert_array_equal(explicit.plant.A, EXPLICIT["plant"]["A"])
    assert explicit.loop is None and explicit.simulation is None


def _ch2(old: str, new: str) -> str:
    assert old in CH2_HINF
    return CH2_HINF.replace(old, new)


@_QUIET
@pytest.mark.parametrize("text, path, match", [
    # the 4 s index horizon is longer than the 2 s simulated
    (_ch2("  duration: 5.0 ", "  duration: 2.0 "), "simulation.index_horizon", "out of range"),
    (_ch2("  dt: 0.001                 # s, RK4 step of the plant\n  duration: 5.0",
          "  dt: 0.05\n  duration: 0.04").replace("index_horizon: 4.0", "index_horizon: 0.01"),
     "simulation.cases.without_disturbance", "dt must be positive and at most the duration"),
    (_ch2("Mu: 100", "Mu: 1.0e-320"), "computed_torque.uncertainty_weight", "cannot be realized"),
    (_ch2("Ms: 2.2", "Ms: 1.0e-320"), "computed_torque", "no valid plant"),
])
def test_values_that_fit_alone_but_not_together(text, path, match):
    """Each number passes its own range check; the objects built from them refuse the set."""
    with pytest.raises(SpecError, match=match) as info:
        read_problem(spec(text))
    assert info.value.path == path and info.value.line is not None


def check_reader_survives(text: str) -> None:
    """parse_spec then read_problem: only the toolbox's own errors may come out."""
    try:
        parsed = parse_spec(text, "fuzz.yaml")
        read_problem(parsed)
    except SpecError as err:
        assert err.file == "fuzz.yaml"
        assert err.message and isinstance(err.message, str)
        assert err.line is None or err.line >= 1
        str(err)
    except SynthesisError:
        pass


# Text mutations of the reference spec: cut, delete, insert, duplicate, swap, replace.
_SNIPPETS = ["\n", " ", "  ", ":", "- ", "[", "]", "{", "}", ",", "#", "'", '"', "&a ", "*a", "!!",
             "!!python/object/apply:os.system ['true']", ".nan", "-.inf", "1e999", "0", "-1", "~",
             "null", "true", "[]", "{}", "? ", "|\n", ">\n", "\t", "%YAML 1.1\n", "---\n", "...\n",
             "\x00", "\ufeff", "é", "1" * 500, "[[1, 2], [3]]", "{Kp: 1}"] + [f"{w}: " for w in VOCABULARY]


@st.composite
def mutated_text(draw):
    text = CH2_HINF
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["cut", "delete", "insert", "dupline", "swaplines", "replace", "retoken"]))
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 80)))
        if op == "cut":
            text = text[:i]
        elif op == "delete":
            text = text[:i] + text[j:]
        elif op == "insert":
            piece = draw(st.sampled_from(_SNIPPETS) | st.text(max_size=8))
            text = text[:i] + piece + text[i:]
        elif op == "replace":
            text = text[:i] + draw(st.text(min_size=1, max_size=3)) + text[i + 1:]
        elif op == "retoken":        # replace a number or word by another token
            words = text.split(" ")
            if words:
                k = draw(st.integers(0, len(words) - 1))
                words[k] = draw(st.sampled_from(_SNIPPETS))
                text = " ".join(words)
        else:
            lines = text.split("\n")
            if len(lines) > 1:
                a = draw(st.integers(0, len(lines) - 1))
                b = draw(st.integers(0, len(lines) - 1))
                if op == "dupline":
                    lines.insert(b, lines[a])
                else:
                    lines[a], lines[b] = lines[b], lines[a]
                text = "\n".join(lines)
    return text


_leaf = (st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.integers()
         | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=10)
         | st.sampled_from(VOCABULARY) | st.sampled_from([0, 1, 2, 3, -1, 0.001, 1e-300, 1e300]))
_numbers = (st.sampled_from([0, 1, 2, 3, 4, -1, 0.0, 0.5, 1e-3, 0.01, 0.1, 1e-12, 1e-320, 5e-324,
                             1e6, 1e12, 1e300, 1.7e308, -1e308, 10**30])
            | st.floats(-1e3, 1e3) | st.floats(allow_nan=False, allow_infinity=False))
_values = st.recursive(_leaf, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(st.sampled_from(VOCABULARY) | st.text(max_size=6), inner, max_size=4),
                       max_leaves=20)


def _slots(tree, out):
    """Every (container, key) pair of a nested structure."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.append((tree, k))
            _slots(v, out)
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.append((tree, i))
            _slots(v, out)
    return out


@st.composite
def mutated_tree(draw):
    """The reference spec or the explicit plant, parsed, with a few leaves or keys changed."""
    base = draw(st.sampled_from(["ch2", "explicit"]))
    tree = copy.deepcopy(yaml.safe_load(CH2_HINF) if base == "ch2" else EXPLICIT)
    for _ in range(draw(st.integers(1, 4))):
        slots = _slots(tree, [])
        if not slots:
            break
        container, key = draw(st.sampled_from(slots))
        op = draw(st.sampled_from(["renumber", "renumber", "replace", "delete", "add", "wrap", "shrink"]))
        if op == "renumber":         # a plausible-looking number where a number was
            numeric = [(c, k) for c, k in slots if isinstance(c[k], (int, float)) and not isinstance(c[k], bool)]
            if numeric:
                container, key = draw(st.sampled_from(numeric))
                container[key] = draw(_numbers)
        elif op == "replace":
            container[key] = draw(_values)
        elif op == "delete":
            del container[key]
        elif op == "add" and isinstance(container, dict):
            container[draw(st.sampled_from(VOCABULARY) | st.text(max_size=6))] = draw(_values)
        elif op == "add":
            container.append(draw(_values))
        elif op == "wrap":
            container[key] = [container[key]]
        elif isinstance(container[key], list) and container[key]:
            container[key] = container[key][:-1]
    if draw(st.booleans()) and isinstance(tree, dict):
        tree["kind"] = draw(st.sampled_from(["hinf", "h2"]))
    return yaml.safe_dump(tree, allow_unicode=draw(st.booleans()), default_flow_style=draw(st.booleans()))


_FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_QUIET
@_FUZZ
@given(mutated_text())
def test_fuzz_mutated_reference_spec(text):
    check_reader_survives(text)


@_QUIET
@_FUZZ
@given(mutated_tree())
def test_fuzz_mutated_structures(text):
    check_reader_survives(text)


@_QUIET
@settings(max_examples=80, deadline=None)
@given(st.recursive(_leaf, lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=30))
def test_fuzz_random_structures(value):
    check_reader_survives(yaml.safe_dump(value))


@_QUIET
@settings(max_examples=100, deadline=None)
@given(st.text(max_size=300) | st.binary(max_size=300).map(lambda b: b.decode("latin-1")))
def test_fuzz_unicode_and_byte_soup(text):
    check_reader_survives(text)


@_QUIET
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400))
def test_fuzz_bytes_through_load_spec(tmp_path, data):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(data)
    try:
        read_problem(load_spec(path))
    except SpecError as err:
        assert err.file == str(path)


EXTREMES = (0, -1, 0.05, 1e-320, 1e300, 1.7e308, 10**400)


def _numeric_paths(tree, path=()):
    if isinstance(tree, dict):
        items = tree.items()
    elif isinstance(tree, list):
        items = enumerate(tree)
    else:
        if isinstance(tree, (int, float)) and not isinstance(tree, bool):
            yield path
        return
    for k, v in items:
        yield from _numeric_paths(v, path + (k,))


@_QUIET
@pytest.mark.parametrize("base", ["ch2", "ch2-no-horizon", "ch2-no-duration", "explicit"])
def test_every_number_at_extreme_values(base):
    """Each number of a valid spec, one at a time, set to zero, negative, tiny, huge, beyond float."""
    text = CH2_HINF if base.startswith("ch2") else yaml.safe_dump(EXPLICIT)
    parsed = spec(text)
    data = copy.deepcopy(parsed.data)
    if base == "ch2-no-horizon":
        del data["simulation"]["index_horizon"]
    if base == "ch2-no-duration":
        del data["simulation"]["duration"], data["simulation"]["index_horizon"]
    for path in list(_numeric_paths(data)):
        for value in EXTREMES:
            mutated = copy.deepcopy(data)
            node = mutated
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = value
            try:
                read_problem(Spec(FILE, text, mutated, parsed.lines))
            except SpecError as err:
                assert err.file == FILE and err.line is not None, (path, value)
            except SynthesisError:
                pass
            except Exception as exc:
                raise AssertionError(f"{'.'.join(map(str, path))} = {value!r} escaped as "
                                     f"{type(exc).__name__}: {exc}") from exc


@_QUIET
def test_fuzz_seeded_soak():
    """A fixed-seed batch of mutations on top of the hypothesis ones, reproducible by seed."""
    rng = random.Random(20261213)
    for _ in range(120):
        text = CH2_HINF
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(text) + 1)
            if rng.random() < 0.5:
                text = text[:i] + rng.choice(_SNIPPETS) + text[i:]
            else:
                text = text[:i] + text[i + rng.randint(1, 20):]
        check_reader_survives(text)
