"""The one curve type: S polynomial segments in the monomial basis, evaluated by Horner's scheme.

Every family only computes coefficients (``geometry · basis``, see :func:`from_geometry`); evaluation,
derivatives and everything built on them (arc length, plotting) are written once, here.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from flythrough.errors import CurveError

#: How far outside [0, 1] a parameter may stray (rounding) before it is an error.
PARAMETER_TOLERANCE = 1e-12


def from_geometry(geometry: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """Monomial coefficients of every segment from its geometry and basis matrix (lecture: ``C = G · M``).

    geometry : (S, m, dim) float, the m geometry entries (points or tangents) of each segment
    basis : (m, d + 1) or (S, m, d + 1) float, one basis matrix for all segments or one per segment
    returns : (S, d + 1, dim) float, coefficient of t^j for segment s at ``[s, j]``
    """
    if basis.ndim == 2:
        return np.einsum("ij,sid->sjd", basis, geometry)
    return np.einsum("sij,sid->sjd", basis, geometry)


class Curve:
    """A piecewise-polynomial curve over the global parameter u in [0, 1].

    Segment k of S covers u in [k/S, (k+1)/S] with local parameter t = u·S - k in [0, 1]. Immutable: the
    arrays are read-only, so derived tables (derivatives, arc length) can be cached safely.

    coefficients : (S, d + 1, dim) float, monomial coefficients in t, ascending powers
    points : (n, dim) float, the points the curve was made from
    key_parameters : (m,) float or None, u at which an interpolating curve passes its keys (closed: m = n + 1)
    """

    def __init__(
        self,
        coefficients: np.ndarray,
        *,
        kind: str,
        points: np.ndarray,
        closed: bool = False,
        key_parameters: np.ndarray | None = None,
    ) -> None:
        self.coefficients = _frozen(coefficients)
        self.points = _frozen(points)
        self.kind = kind
        self.closed = bool(closed)
        self.key_parameters = None if key_parameters is None else _frozen(key_parameters)

    def __repr__(self) -> str:
        return (
            f"Curve(kind={self.kind!r}, segments={self.segments}, degree={self.degree}, dim={self.dim}, "
            f"closed={self.closed})"
        )

    @property
    def segments(self) -> int:
        """Number of segments S."""
        return self.coefficients.shape[0]

    @property
    def degree(self) -> int:
        """Polynomial degree of the segments."""
        return self.coefficients.shape[1] - 1

    @property
    def dim(self) -> int:
        """Dimension of the points."""
        return self.coefficients.shape[2]

    def __call__(self, u: float | np.ndarray) -> np.ndarray:
        """Points at parameters u: ``(..., dim)`` for u of shape ``(...)``."""
        return self._horner(self.coefficients, u)

    def derivative(self, u: float | np.ndarray, order: int = 1) -> np.ndarray:
        """Analytic derivative ``d^order c / du^order`` at u (global parameter), ``(..., dim)``."""
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or not 1 <= order <= 3:
            raise CurveError(f"derivative order must be 1, 2 or 3, got {order!r}")
        return self._horner(self.derivative_coefficients[order - 1], u)

    @cached_property
    def derivative_coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coefficients of the first three derivatives in the global u (chain rule factor S per order)."""
        result = []
        coefficients = self.coefficients
        for _ in range(3):
            powers = np.arange(1, coefficients.shape[1], dtype=np.float64)
            if powers.size == 0:
                coefficients = np.zeros_like(coefficients[:, :1])
            else:
                coefficients = coefficients[:, 1:] * (powers[None, :, None] * self.segments)
            result.append(_frozen(coefficients))
        return tuple(result)

    def locate(self, u: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index k and local parameter t in [0, 1] of each u (u = 1 lies at t = 1 of the last)."""
        u = np.asarray(u, dtype=np.float64)
        if u.size and not (u.min() >= -PARAMETER_TOLERANCE and u.max() <= 1.0 + PARAMETER_TOLERANCE):
            bad = u[(u < -PARAMETER_TOLERANCE) | (u > 1.0 + PARAMETER_TOLERANCE) | np.isnan(u)].ravel()[0]
            raise CurveError(f"curve parameter u must lie in [0, 1], got {bad!r}")
        scaled = np.clip(u, 0.0, 1.0) * self.segments
        k = np.minimum(scaled.astype(np.intp), self.segments - 1)
        return k, scaled - k

    def _horner(self, coefficients: np.ndarray, u: float | np.ndarray) -> np.ndarray:
        # One contiguous 1-D gather per power and coordinate is ~4x faster than gathering (N, d + 1, dim)
        # blocks and running Horner on strided views; the result is returned as a transposed view.
        k, t = self.locate(u)
        flat_k, flat_t = k.ravel(), t.ravel()
        by_power = np.ascontiguousarray(coefficients.transpose(1, 2, 0))  # (d + 1, dim, S), tiny
        result = np.empty((self.dim, flat_k.size))
        for d in range(self.dim):
            value = np.take(by_power[-1, d], flat_k)
            for j in range(by_power.shape[0] - 2, -1, -1):
                value *= flat_t
                value += np.take(by_power[j, d], flat_k)
            result[d] = value
        return result.T.reshape(*np.shape(u), self.dim)


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array
