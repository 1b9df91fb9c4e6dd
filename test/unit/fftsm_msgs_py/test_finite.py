"""fftsm_msgs_py.finite: the compiled finiteness test of the 1 kHz paths, against numpy's
``np.isfinite`` on every kind of array the codecs and the models pass, and a non-finite entry
at every place of a vector (a loop that skips the first or the last entry passes a test of a
NaN in the middle)."""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_msgs_py.finite import FLOAT64, all_finite, finite_vector

SPECIALS = (np.nan, np.inf, -np.inf)


def _kinds(v: np.ndarray) -> dict[str, np.ndarray]:
    """``v`` (float64, 1-D) as each kind of vector a caller may hold."""
    readonly = v.copy()
    readonly.flags.writeable = False
    doubled = np.repeat(v, 2)  # (every second entry of it is v)
    frozen = doubled.copy()
    frozen.flags.writeable = False
    return {'contiguous': v.copy(), 'read-only': readonly, 'strided': doubled[::2],
            'read-only strided': frozen[::2], 'from a buffer': np.frombuffer(v.tobytes())}


@pytest.mark.parametrize('size', [1, 2, 7, 30])
def test_a_non_finite_entry_is_found_at_every_place_of_every_kind_of_vector(size: int) -> None:
    base = np.linspace(-3.0, 4.0, size)
    for name, v in _kinds(base).items():
        assert all_finite(v), name
        assert finite_vector(v, size), name
    for place in range(size):
        for special in SPECIALS:
            bad = base.copy()
            bad[place] = special
            for name, v in _kinds(bad).items():
                assert not all_finite(v), (name, place, special)
                assert not finite_vector(v, size), (name, place, special)


def test_the_kinds_are_what_they_say() -> None:
    """(The vectors above are the layouts and flags the compiled loop is typed for.)"""
    kinds = _kinds(np.arange(4.0))
    assert kinds['contiguous'].flags.c_contiguous and kinds['contiguous'].flags.writeable
    assert not kinds['read-only'].flags.writeable
    assert not kinds['strided'].flags.c_contiguous
    assert not kinds['read-only strided'].flags.c_contiguous
    assert not kinds['read-only strided'].flags.writeable
    assert not kinds['from a buffer'].flags.writeable
    for v in kinds.values():
        assert v.dtype is FLOAT64
        np.testing.assert_array_equal(v, np.arange(4.0))


@pytest.mark.parametrize('dtype', ['<f4', '>f8', '<f2', '<c16'])
def test_other_float_types_go_to_numpy_and_are_not_the_1khz_vector(dtype: str) -> None:
    for place in range(5):
        v = np.linspace(1.0, 2.0, 5).astype(dtype)
        assert all_finite(v) and np.isfinite(v).all()
        assert not finite_vector(v, 5)  # (the caller converts it and checks it in full)
        v[place] = np.nan
        assert not all_finite(v), place
        assert not finite_vector(v, 5)


@pytest.mark.parametrize('shape', [(0,), (3, 4), (2, 3, 2), ()])
def test_arrays_of_other_shapes_agree_with_numpy(shape: tuple[int, ...]) -> None:
    size = int(np.prod(shape, dtype=int))
    base = np.linspace(0.5, 1.5, size).reshape(shape)
    assert all_finite(base)
    for place in range(size):
        for special in SPECIALS:
            bad = base.copy()
            bad.reshape(-1)[place] = special
            assert all_finite(bad) == bool(np.isfinite(bad).all()) is False, (place, special)
            assert all_finite(bad.T) is False  # (a transposed view: not contiguous)


def test_all_finite_answers_a_bool() -> None:
    for v in (np.ones(3), np.full(3, np.nan), np.ones((2, 2)), np.full((2, 2), np.inf)):
        assert type(all_finite(v)) is bool


def test_finite_vector_wants_the_shape_n_exactly() -> None:
    v = np.ones(7)
    assert finite_vector(v, 7)
    assert finite_vector(np.zeros(0), 0)
    for n in (0, 6, 8):
        assert not finite_vector(v, n), n
    for shaped in (v.reshape(7, 1), v.reshape(1, 7), np.float64(1.0), np.ones((7, 7))):
        assert not finite_vector(shaped, 7), np.shape(shaped)


def test_finite_vector_wants_an_ndarray() -> None:
    for value in ([1.0] * 7, tuple([1.0] * 7), 1.0, None, 'abcdefg'):
        assert not finite_vector(value, 7), value
