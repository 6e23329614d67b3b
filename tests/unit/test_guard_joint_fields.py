"""The guard's written-out check of the five joint fields (``GuardedLaw._checked`` when a law
reads ``q, q̇, q_ref, q̇_ref, q̈_ref``): shapes judged by the lists' lengths and the float sum.

References: the fields' own ``tolist`` (the values the law receives, bit for bit), the shape
named in the refusal (the array's own ``shape``), the index of the non-finite entry, and the
same law stepped on the float64 conversion of a sample it converts.
"""

import re
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.errors import MeasurementError
from runtime.laws.base import JOINT_FIELDS, Measurement

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
LAWS = ["ch2_hinf", "ch4_neural", "ch3_lpv_sf"]


def sample(seed=0):
    return Measurement(*(0.04 * np.random.default_rng(seed).standard_normal((5, 3))))


def with_field(m, name, value):
    return Measurement(**{**m.__dict__, name: value})


@pytest.fixture(scope="module", params=LAWS)
def law(request):
    return runtime.load(ARTIFACTS / f"{request.param}.h5", allow_unverified=True)


def test_float64_fields_are_passed_as_their_own_floats_and_the_same_sample(law):
    m = sample()
    checked, values = law._checked(m)
    assert checked is m
    assert values == [getattr(m, name).tolist() for name in JOINT_FIELDS]
    assert all(type(x) is float for row in values for x in row)


@pytest.mark.parametrize("name", JOINT_FIELDS)
@pytest.mark.parametrize("bad", [np.zeros((3, 1)), np.zeros((3, 0)), np.zeros((3, 2, 1)),
                                 np.zeros((1, 3)), np.zeros(()), np.zeros(2), np.zeros(4)],
                         ids=lambda a: str(a.shape))
def test_every_field_of_another_shape_is_refused_naming_it_and_its_shape(law, name, bad):
    law.reset()
    before = law.step(0.0, sample(1)).u
    law.reset()
    message = "^" + re.escape(f"{name} has shape {bad.shape}, expected (3,)") + "$"
    with pytest.raises(MeasurementError, match=message):
        law.step(0.0, with_field(sample(), name, bad))
    assert np.array_equal(law.step(0.0, sample(1)).u, before)     # nothing was committed


@pytest.mark.parametrize("name", JOINT_FIELDS)
@pytest.mark.parametrize("entry", [0, 2])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_entry_of_any_field_is_named(law, name, entry, value):
    field = sample().__dict__[name].copy()
    field[entry] = value
    with pytest.raises(MeasurementError, match=rf"^{name}\[{entry}\] is {value!r}, not finite$"):
        law._checked(with_field(sample(), name, field))


def test_finite_entries_whose_sum_overflows_are_accepted(law):
    m = with_field(sample(), "qdd_ref", np.array([1e308, 1e308, 0.0]))
    checked, values = law._checked(m)
    assert checked is m and values[4] == [1e308, 1e308, 0.0]


@pytest.mark.parametrize("convert", [
    lambda a: a.astype(np.float32), lambda a: a.astype(">f8"), lambda a: a.tolist(),
    lambda a: np.asarray(a).view(np.matrix)[0].A1.view(type("Sub", (np.ndarray,), {}))],
    ids=["float32", "big-endian float64", "list", "ndarray subclass"])
def test_other_real_arrays_are_read_as_their_float64_conversion(law, convert):
    m = sample()
    given = with_field(m, "qd", convert(m.qd))
    checked, values = law._checked(given)
    assert checked is not given and type(checked.qd) is np.ndarray
    assert checked.qd.dtype == np.float64
    assert values[1] == np.asarray(convert(m.qd), dtype=np.float64).tolist()
    law.reset()
    u = law.step(0.0, given).u
    law.reset()
    assert np.array_equal(u, law.step(0.0, checked).u)


# The general loop (a law reading other fields: lpv_wu96 reads y (2,), rho (1,), rho_dot (1,)).

def wu96_sample():
    zero = np.zeros(2)
    return Measurement(zero, zero, zero, zero, zero, rho=np.array([0.3]),
                       rho_dot=np.array([-0.2]), y=np.array([0.01, -0.02]))


@pytest.fixture(scope="module")
def wu96():
    return runtime.load(ARTIFACTS / "lpv_wu96.h5", allow_unverified=True)


def test_general_loop_passes_the_fields_own_floats(wu96):
    m = wu96_sample()
    checked, values = wu96._checked(m)
    assert checked is m and values == [m.y.tolist(), m.rho.tolist(), m.rho_dot.tolist()]


@pytest.mark.parametrize("name,size", [("y", 2), ("rho", 1), ("rho_dot", 1)])
@pytest.mark.parametrize("shape", [(2, 1), (1, 1), (), (3,), (1, 0)], ids=str)
def test_general_loop_refuses_another_shape_naming_the_field(wu96, name, size, shape):
    if shape == (size,):
        pytest.skip("the field's own shape")
    message = "^" + re.escape(f"{name} has shape {shape}, expected ({size},)") + "$"
    with pytest.raises(MeasurementError, match=message):
        wu96._checked(with_field(wu96_sample(), name, np.zeros(shape)))


@pytest.mark.parametrize("name,entry", [("y", 1), ("rho", 0), ("rho_dot", 0)])
def test_general_loop_names_a_non_finite_entry(wu96, name, entry):
    field = getattr(wu96_sample(), name).copy()
    field[entry] = np.nan
    with pytest.raises(MeasurementError, match=rf"^{name}\[{entry}\] is nan, not finite$"):
        wu96._checked(with_field(wu96_sample(), name, field))


def test_general_loop_reads_a_float32_field_as_its_float64_conversion(wu96):
    m = wu96_sample()
    checked, values = wu96._checked(with_field(m, "y", m.y.astype(np.float32)))
    assert checked.y.dtype == np.float64
    assert values[0] == m.y.astype(np.float32).astype(np.float64).tolist()
