"""freq_response at an array of points equals the point-by-point evaluation, and both equal
the closed form of a first-order system."""

import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from magbearing.analysis.sensitivity import freq_response

CLOSED_FORM_RTOL = 1e-13


def test_array_of_points_equals_each_point():
    rng = np.random.default_rng(3)
    A, B = rng.standard_normal((5, 5)), rng.standard_normal((5, 2))
    C, D = rng.standard_normal((3, 5)), rng.standard_normal((3, 2))
    z = np.exp(2j * math.pi * np.geomspace(1.0, 5e3, 257) * 1e-4)
    batch = freq_response(A, B, C, D, z)
    assert batch.shape == (z.size, 3, 2)
    assert_array_equal(batch, np.array([freq_response(A, B, C, D, zi) for zi in z]))


def test_first_order_closed_form():
    a, b, c, d = 0.9, 0.5, 2.0, 0.25          # G(z) = c b / (z - a) + d
    z = np.exp(1j * np.linspace(0.01, math.pi, 50))
    got = freq_response(np.array([[a]]), np.array([[b]]), np.array([[c]]), np.array([[d]]), z)
    assert_allclose(got[:, 0, 0], c * b / (z - a) + d, rtol=CLOSED_FORM_RTOL)
