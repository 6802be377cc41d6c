"""Property-based tests over every field of every parameter dataclass.

For any value of any field (floats incl. NaN/Inf/1e300/subnormals, integers up to
10**400, bools, strings, complex, None, numpy scalars of every dtype kind, nested lists
and arrays of any shape), constructing the dataclass either

- raises :class:`quadsym.ParameterError` whose message names ``Class.field`` (or the
  field, for a rule across fields) and shows the value -- never a TypeError,
  OverflowError, numpy FloatingPointError or a RuntimeWarning (numpy errors raise and
  warnings are errors inside these tests); or
- succeeds, and then every field is stored normalised (float, tuples of floats, str,
  bool), every number is finite, and the flattened parameter vectors of a run and the
  hover speed are finite.

The oracle for "normalised" is the type and value of each field's default (independent of
the validators), and a second property checks that every accepted representation of a
default (int, numpy float, list, array, Fraction ...) is stored equal to the default.
"""
import dataclasses
import decimal
import fractions
import functools
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from hypothesis.extra import numpy as npst

from quadsym import ControllerConfig, Gains, ParameterError, Params, Scenario, Vehicle
from quadsym.theta import controller_theta, plant_theta

PARTS = {Vehicle: "vehicle", Gains: "gains", ControllerConfig: "config", Scenario: "scenario"}
FIELDS = [(cls, f.name) for cls in PARTS for f in dataclasses.fields(cls)]
#: Fields whose None means something (derived from other fields), besides Params' parts.
NONE_MEANS_DERIVED = {(Gains, "alpha_2")}

DTYPES = [np.float16, np.float32, np.float64, np.longdouble, np.int8, np.int16, np.int32,
          np.int64, np.uint8, np.uint64, np.bool_, np.complex64, np.complex128,
          np.dtype("datetime64[s]"), np.dtype("timedelta64[s]"), np.dtype("U3"), np.dtype("S3")]

numpy_scalars = st.sampled_from(DTYPES).flatmap(
    lambda dt: npst.from_dtype(np.dtype(dt), allow_nan=True, allow_infinity=True)
    if np.dtype(dt).kind in "fc" else npst.from_dtype(np.dtype(dt)))
numpy_arrays = st.sampled_from(DTYPES[:13]).flatmap(
    lambda dt: npst.arrays(dt, npst.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)))
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e308, max_value=1e308).map(lambda x: x * 1e300 if abs(x) > 1 else x),
    st.integers(min_value=-10 ** 400, max_value=10 ** 400),
    st.booleans(), st.none(), st.text(max_size=6), st.binary(max_size=3),
    st.complex_numbers(allow_nan=True, allow_infinity=True),
    st.sampled_from(["1.0", "filter", "none", "ft", decimal.Decimal("1.0"), fractions.Fraction(1, 3),
                     1e300, -1e300, 5e-324, 10 ** 400, object()]),
    numpy_scalars)
anything = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.lists(inner, max_size=5).map(tuple),
                            numpy_arrays, st.dictionaries(st.text(max_size=2), inner, max_size=2)),
    max_leaves=15)


def near(default):
    """Values shaped like ``default`` (same nesting), with arbitrary numbers in them (one
    strategy object per default, so Hypothesis validates it once, not once per example)."""
    return _near(repr(default), default)


@functools.lru_cache(maxsize=None)
def _near(_key, default):
    num = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(min_value=-10, max_value=10),
                    st.floats(min_value=-1e308, max_value=1e308),
                    st.sampled_from([default if isinstance(default, float) else 1.0, 1e300,
                                     5e-324, 0.0, -0.0, 10 ** 400, True]),
                    st.integers(-10, 10), numpy_scalars)
    if isinstance(default, bool):
        return st.one_of(st.booleans(), st.sampled_from([np.True_, np.False_, 0, 1]))
    if isinstance(default, str):
        return st.one_of(st.text(max_size=8), st.sampled_from(
            ["filter", "backward", "exact", "plant", "zero", "none", "torque", "accel", "FILTER"]))
    if isinstance(default, tuple):
        inner = [near(x) for x in default]
        return st.one_of(st.tuples(*inner), st.tuples(*inner).map(list),
                         st.tuples(*inner).map(lambda t: np.array(t, dtype=object)),
                         st.lists(inner[0], max_size=len(default) + 2))
    return num


def _shown(value):
    """The texts by which a message may show ``value``: its repr or a part's."""
    from quadsym.validation import show
    out = [show(value)]
    if isinstance(value, (tuple, list)) or (isinstance(value, np.ndarray) and value.ndim):
        for x in list(value)[:6]:
            out += _shown(x)
    return out


def _normalised_like(stored, default):
    """True if ``stored`` has the structure and Python types of ``default`` and is finite."""
    if isinstance(default, bool):
        return type(stored) is bool
    if isinstance(default, str):
        return type(stored) is str
    if isinstance(default, tuple):
        return (type(stored) is tuple and len(stored) == len(default)
                and all(_normalised_like(s, d) for s, d in zip(stored, default)))
    return type(stored) is float and math.isfinite(stored)


def _leaves(value):
    if isinstance(value, (tuple, list)) or (isinstance(value, np.ndarray) and value.ndim):
        for x in value:
            yield from _leaves(x)
    else:
        yield value[()] if isinstance(value, np.ndarray) else value


def _acceptable(value, default):
    """The acceptance rule, written independently of quadsym.validation: numbers are finite
    reals (ints, floats, numpy ints/floats, Fractions) and never bools; flags are bools;
    choices are strings."""
    if isinstance(default, bool):
        return isinstance(value, (bool, np.bool_))
    if isinstance(default, str):
        return isinstance(value, str)
    ok_types = (int, float, np.integer, np.floating, fractions.Fraction)
    for leaf in _leaves(value):
        if isinstance(leaf, (bool, np.bool_, np.timedelta64)) or not isinstance(leaf, ok_types):
            return False
        try:
            if not math.isfinite(float(leaf)):
                return False
        except OverflowError:
            return False
    return True


def _check(cls, name, value):
    kw = {name: value}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            try:
                obj = cls(**kw)
            except ParameterError as exc:
                msg = str(exc)
                assert "\n" not in msg
                assert f"{cls.__name__}." in msg and name in msg, msg
                assert any(s in msg for s in _shown(value)), (msg, value)
                return None
            try:        # the rules across parts name the field and show its stored value
                params = Params(**{PARTS[cls]: obj})
            except ParameterError as exc:
                msg = str(exc)
                assert msg.startswith("Params") and "\n" not in msg
                assert name in msg and repr(getattr(obj, name)) in msg, (msg, value)
                return None
            field_default = {f.name: f.default for f in dataclasses.fields(cls)}[name]
            if not (value is None and (cls, name) in NONE_MEANS_DERIVED):
                assert _acceptable(value, 1.0 if field_default is None else field_default), value
            for f in dataclasses.fields(cls):
                default = f.default if f.default is not None else 1.0
                if f.name == "references":
                    default = tuple((0.0, (0.0, 0.0, 0.0)) for _ in getattr(obj, f.name))
                assert _normalised_like(getattr(obj, f.name), default), (f.name, getattr(obj, f.name))
            for c in ("ft", "pd") if not params.gains.is_pd else ("pd",):
                assert np.all(np.isfinite(controller_theta(params.vehicle, params.gains_for(c),
                                                           params.config)))
            assert np.all(np.isfinite(plant_theta(params.vehicle, params.scenario)))
            assert math.isfinite(params.vehicle.hover_rotor_speed)
            assert np.all(np.isfinite(params.scenario.initial_state()))
            return obj


@pytest.mark.parametrize("cls,name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_value_is_rejected_by_name_or_stored_normalised(cls, name, data):
    value = data.draw(anything, label="value")
    obj = _check(cls, name, value)
    if obj is not None and (cls, name) not in NONE_MEANS_DERIVED:
        assert value is not None


@pytest.mark.parametrize("cls,name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_values_shaped_like_the_default(cls, name, data):
    default = dict((f.name, f.default) for f in dataclasses.fields(cls))[name]
    _check(cls, name, data.draw(near(1.0 if default is None else default), label="value"))


def _representations(value):
    """Equivalent spellings of a default: numpy scalars, ints, lists, arrays, Fractions."""
    if isinstance(value, (bool, str)):
        return [value, np.bool_(value)] if isinstance(value, bool) else [value, np.str_(value)]
    if isinstance(value, tuple):
        reps = [list(value), tuple(value)]
        if all(isinstance(x, float) for x in value):
            reps += [np.array(value), np.array(value, dtype=object), [np.float64(x) for x in value]]
        reps += [tuple(r) for r in zip(*[_representations(x)[:2] for x in value])]
        return reps
    reps = [value, np.float64(value), np.array(value), fractions.Fraction(value)]
    if float(value).is_integer():
        reps += [int(value), np.int64(int(value))]
    return reps


@pytest.mark.parametrize("cls,name", FIELDS, ids=[f"{c.__name__}.{n}" for c, n in FIELDS])
def test_every_spelling_of_the_default_is_stored_as_the_default(cls, name):
    ref = cls()
    for rep in _representations(getattr(ref, name)):
        obj = _check(cls, name, rep)
        assert obj == ref, (rep, getattr(obj, name), getattr(ref, name))


@pytest.mark.parametrize("name,cls", [(n, c) for c, n in PARTS.items()])
@settings(max_examples=60, deadline=None)
@given(value=anything)
def test_params_parts_must_be_their_dataclass(name, cls, value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            p = Params(**{name: value})
        except ParameterError as exc:
            assert f"Params.{name} = " in str(exc)
        else:
            assert value is None and getattr(p, name) == cls()


@settings(max_examples=100, deadline=None)
@given(value=anything)
def test_plant_theta_effectiveness_and_gains_for_reject_by_name(value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            try:
                th = plant_theta(Vehicle(), Scenario(), value)
            except ParameterError as exc:
                assert str(exc).startswith("plant_theta.effectiveness = "), str(exc)
            else:
                eff = th[-4:]
                assert np.all((eff >= 0) & (eff <= 1)) and np.all(np.isfinite(th))
            try:
                g = Params().gains_for(value)
            except ParameterError as exc:
                assert str(exc).startswith("controller = ") and "must be one of ('ft', 'pd')" in str(exc)
            else:
                assert value in ("ft", "pd") and isinstance(g, Gains)
