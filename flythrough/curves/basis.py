"""Basis matrices of the lecture, in its convention ``r(t) = G · M · u(t)``.

``G`` holds one segment's geometry (points, or points and tangents) as columns, ``u(t) = (1, t, t², t³)`` and
``M`` is the basis matrix: row i of ``M`` holds the monomial coefficients of the blending function ``b_i(t)`` that
weighs geometry entry i. Every family builds its segments from one of these (or a per-segment variant).
"""

from __future__ import annotations

import numpy as np

#: Linear interpolation between two points.
LINEAR = np.array([[1.0, -1.0], [0.0, 1.0]])

#: Bézier: the Bernstein polynomials (1-t)³, 3t(1-t)², 3t²(1-t), t³ (lecture, M_B).
BEZIER = np.array(
    [
        [1.0, -3.0, 3.0, -1.0],
        [0.0, 3.0, -6.0, 3.0],
        [0.0, 0.0, 3.0, -3.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

#: Uniform cubic B-spline (lecture, M_S, with its factor 1/6).
BSPLINE = np.array(
    [
        [1.0, -3.0, 3.0, -1.0],
        [4.0, 0.0, -6.0, 3.0],
        [1.0, 3.0, 3.0, -3.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
) / 6.0

#: Cubic Hermite: geometry (p0, p1, m0, m1), end points and end tangents in the local parameter.
HERMITE = np.array(
    [
        [1.0, 0.0, -3.0, 2.0],
        [0.0, 0.0, 3.0, -2.0],
        [0.0, 1.0, -2.0, 1.0],
        [0.0, 0.0, -1.0, 1.0],
    ]
)

#: Natural cubic spline segment: geometry (p_i, p_i+1, m_i, m_i+1), m the second derivatives (unit spacing).
NATURAL = np.array(
    [
        [1.0, -1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -1.0 / 3.0, 0.5, -1.0 / 6.0],
        [0.0, -1.0 / 6.0, 0.0, 1.0 / 6.0],
    ]
)


def vandermonde(parameters: np.ndarray, degree: int) -> np.ndarray:
    """Rows ``u(t_i) = (1, t_i, ..., t_i^degree)``: ``(n, degree + 1)``, the transpose of the lecture's ``A``."""
    return np.asarray(parameters, dtype=np.float64)[:, None] ** np.arange(degree + 1)


def interpolation_basis(parameters: np.ndarray) -> np.ndarray:
    """The lecture's ``M_I = A⁻¹`` for interpolation at the given local parameters, ``(n, n)``."""
    return np.linalg.inv(vandermonde(parameters, len(parameters) - 1).T)


#: Uniform cubic interpolation at t = 0, 1/3, 2/3, 1 (lecture, M_I).
INTERPOLATION = interpolation_basis(np.array([0.0, 1.0, 2.0, 3.0]) / 3.0)

#: Uniform Catmull-Rom: tangents (p2 - p0) / 2 and (p3 - p1) / 2 in Hermite form.
CATMULL_ROM = np.array(
    [
        [0.0, 0.0, -0.5, 0.0],
        [1.0, 0.0, 0.0, -0.5],
        [0.0, 1.0, 0.5, 0.0],
        [0.0, 0.0, 0.0, 0.5],
    ]
) @ HERMITE

#: The fixed basis matrix of each family that has one (the others vary per segment or per point set).
BASIS_MATRICES: dict[str, np.ndarray] = {
    "linear": LINEAR,
    "piecewise-cubic": INTERPOLATION,
    "bezier": BEZIER,
    "bspline": BSPLINE,
    "natural": NATURAL,
    "catmull-rom": CATMULL_ROM,
    "kochanek-bartels": HERMITE,
}
for _matrix in (*BASIS_MATRICES.values(), INTERPOLATION):
    _matrix.setflags(write=False)


def blending_functions(basis: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """``b(t) = M · u(t)`` for every t: ``(..., m)`` weights of the m geometry entries."""
    basis = np.asarray(basis, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    return (t[..., None] ** np.arange(basis.shape[1])) @ basis.T
