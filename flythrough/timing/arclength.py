"""Arc length s(u) of a curve and its inverse u(s), exact to float64 rounding and vectorised.

The lecture's arc-length table (subdivide, accumulate, search, interpolate), made exact:

1. The speed |p'(t)| of each segment comes straight from its monomial coefficients (Horner).
2. Each segment is integrated by Gauss-Legendre on intervals that are halved adaptively until halving changes
   the integral by less than ``rtol`` of the length; the halves are the table, so s at every node is exact.
3. s(u) is the node's s plus Gauss-Legendre over the rest of its interval.
4. u(s) starts from a cubic Hermite in s through the nodes with the exact slope dt/ds = 1 / |p'(t)|
   (slopes limited so the guess stays monotone, which also tames zero speed), then takes safeguarded
   Newton steps (bisection where Newton would leave the interval) until |s(u) - s| <= 1e-14 · L.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from flythrough.errors import TimingError
from flythrough.timing.solve import increasing_root

#: Gauss-Legendre nodes and weights on [0, 1].
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W
#: Equal intervals each segment starts with before adaptive halving.
INITIAL_INTERVALS = 64
#: Halving depth limit (2**-40 of a segment is far below any speed feature float64 can show).
MAX_DEPTH = 40
#: Accepted |s(u) - s| in u(s), relative to the length (the contract is 1e-9; splines reaches ~5e-12).
INVERSE_TOLERANCE = 1e-14
#: How far outside [0, 1] (u) or [0, L] (s, relative) an argument may stray (rounding) before it is an error.
PARAMETER_TOLERANCE = 1e-12
DISTANCE_TOLERANCE = 1e-9

Array = np.ndarray


class ArcLength:
    """Arc length of a curve of :mod:`flythrough.curves`: ``length``, ``s(u)``, ``u(s)``, ``key_lengths``.

    curve : a :class:`~flythrough.curves.Curve`; its segment k covers u in [k/S, (k+1)/S]
    rtol : relative accuracy of the length (and of every s on the table)
    """

    def __init__(self, curve: object, *, rtol: float = 1e-10) -> None:
        coefficients = getattr(curve, "coefficients", None)
        if not isinstance(coefficients, np.ndarray) or coefficients.ndim != 3 or coefficients.shape[0] < 1:
            raise TimingError(f"ArcLength needs a flythrough curve with (S, d + 1, dim) coefficients, got {curve!r}")
        if not (isinstance(rtol, float) and 1e-15 <= rtol <= 1e-3):
            raise TimingError(f"ArcLength: rtol must be a float in [1e-15, 1e-3], got {rtol!r}")
        self.curve = curve
        self.segments = coefficients.shape[0]
        powers = np.arange(1, coefficients.shape[1], dtype=np.float64)
        slope = coefficients[:, 1:] * powers[None, :, None] if powers.size else np.zeros_like(coefficients)
        # p'(t) coefficients as (dim, d, S): one contiguous Horner pass per dimension is the fast layout.
        self._slope_coefficients = np.ascontiguousarray(slope.transpose(2, 1, 0))
        self._build_table(rtol)

    def __repr__(self) -> str:
        return f"ArcLength({self.curve!r}, length={self.length!r})"

    # -- table ------------------------------------------------------------------------------------------------

    def _build_table(self, rtol: float) -> None:
        """Adaptive Gauss-Legendre per segment; the accepted halves (sorted by u) are the table."""
        S = self.segments
        edges = np.linspace(0.0, 1.0, INITIAL_INTERVALS + 1)
        seg = np.repeat(np.arange(S), INITIAL_INTERVALS)
        a, b = np.tile(edges[:-1], S), np.tile(edges[1:], S)
        whole = self._integrate(seg, a, b)
        _finite(whole, seg)
        done: list[tuple[Array, ...]] = []
        accepted_length = 0.0
        for depth in range(MAX_DEPTH + 1):
            mid = 0.5 * (a + b)
            left, right = self._integrate(seg, a, mid), self._integrate(seg, mid, b)
            _finite(left + right, seg)
            estimate = accepted_length + float(np.sum(left + right))
            # Each interval may use its share (width / S) of the error budget.
            good = np.abs(whole - (left + right)) <= 0.1 * rtol * estimate * (b - a) / S
            if depth == MAX_DEPTH:
                good[:] = True
            done.extend([(seg[good], a[good], mid[good], left[good]), (seg[good], mid[good], b[good], right[good])])
            accepted_length += float(np.sum(left[good] + right[good]))
            rest = ~good
            if not rest.any():
                break
            seg = np.concatenate([seg[rest], seg[rest]])
            a, b = np.concatenate([a[rest], mid[rest]]), np.concatenate([mid[rest], b[rest]])
            whole = np.concatenate([left[rest], right[rest]])
        seg, a, b, pieces = (np.concatenate(column) for column in zip(*done, strict=True))
        order = np.lexsort((a, seg))
        self._seg, self._a, self._b, pieces = seg[order], a[order], b[order], pieces[order]
        ends = np.cumsum(pieces)
        self._s0 = np.concatenate([[0.0], ends[:-1]])
        self._pieces = pieces
        self.length = float(ends[-1])
        self._u0 = (self._seg + self._a) / S

    def _speed(self, seg: Array, t: Array) -> Array:
        """|p_seg'(t)|, the speed in the local parameter; t has seg's shape or one more leading axis.

        The samples stay on the last (contiguous) axis: numpy broadcasts fast along it.
        """
        squared = np.zeros(t.shape)
        for per_power in self._slope_coefficients:  # (d, S) for one dimension
            picked = per_power[:, seg]
            value = picked[-1] * np.ones(t.shape)
            for j in range(picked.shape[0] - 2, -1, -1):
                value *= t
                value += picked[j]
            squared += value * value
        return np.sqrt(squared)

    def _integrate(self, seg: Array, a: Array, b: Array) -> Array:
        """Gauss-Legendre of the speed over [a, b] of segment seg, all (n,)."""
        width = b - a
        nodes = a + width * _GL_X[:, None]  # (k, n)
        return _GL_W @ self._speed(seg, nodes) * width

    # -- public maps --------------------------------------------------------------------------------------------

    @property
    def table(self) -> tuple[Array, Array]:
        """The nodes ``(u, s)``, each (m + 1,), from (0, 0) to (1, L): the exact arc-length table."""
        return np.append(self._u0, 1.0), np.append(self._s0, self.length)

    def speed(self, u: float | Array) -> Array:
        """|c'(u)|, the speed in the global parameter (length per unit of u), same shape as u."""
        u = _checked(u, "u", 1.0, PARAMETER_TOLERANCE)
        k = np.minimum((u * self.segments).astype(np.intp), self.segments - 1)
        return (self._speed(k, u * self.segments - k) * self.segments)[()]

    def s(self, u: float | Array) -> Array:
        """Arc length from the start to u, same shape as u; s(0) = 0 and s(1) = L exactly."""
        u = _checked(u, "u", 1.0, PARAMETER_TOLERANCE)
        flat = u.ravel()
        j = np.clip(np.searchsorted(self._u0, flat, side="right") - 1, 0, self._u0.size - 1)
        t = np.clip(flat * self.segments - self._seg[j], self._a[j], self._b[j])
        s = self._s0[j] + self._integrate(self._seg[j], self._a[j], t)
        return np.where(flat == 1.0, self.length, np.where(flat == 0.0, 0.0, s)).reshape(u.shape)[()]

    def u(self, s: float | Array) -> Array:
        """Smallest curve parameter with arc length s from the start, same shape as s; u(L) = 1 exactly.

        s : float or array in [0, L]
        """
        s = _checked(s, "s", self.length, DISTANCE_TOLERANCE)
        flat = s.ravel()
        if self.length == 0.0:
            return np.zeros(s.shape)[()]
        j = np.clip(np.searchsorted(self._s0, flat, side="left") - 1, 0, self._s0.size - 1)
        seg, a, b, s0, piece = self._seg[j], self._a[j], self._b[j], self._s0[j], self._pieces[j]
        guess = self._hermite_guess(flat, seg, a, b, s0, piece)

        def residual(t: Array, index: Array) -> tuple[Array, Array]:
            return s0[index] + self._integrate(seg[index], a[index], t), self._speed(seg[index], t)

        t = increasing_root(residual, flat, a, b, guess, ftol=INVERSE_TOLERANCE * self.length)
        u = (seg + t) / self.segments
        return np.where(flat >= self.length, 1.0, np.where(flat <= 0.0, 0.0, u)).reshape(s.shape)[()]

    def _hermite_guess(self, s: Array, seg: Array, a: Array, b: Array, s0: Array, piece: Array) -> Array:
        """Cubic Hermite t(s) on each interval with slopes dt/ds = 1/speed, limited to keep it monotone."""
        width = b - a
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(piece > 0.0, (s - s0) / piece, 0.0)
            # dt/dx at both ends in units of the interval; Fritsch-Carlson: at most 3 keeps t(x) monotone.
            m0 = np.minimum(np.divide(piece, self._speed(seg, a) * width), 3.0)
            m1 = np.minimum(np.divide(piece, self._speed(seg, b) * width), 3.0)
        m0, m1 = np.nan_to_num(m0, nan=3.0), np.nan_to_num(m1, nan=3.0)
        x = np.clip(x, 0.0, 1.0)
        h10, h01, h11 = x * (1.0 - x) ** 2, x * x * (3.0 - 2.0 * x), x * x * (x - 1.0)
        return a + width * (h10 * m0 + h01 + h11 * m1)

    @cached_property
    def key_lengths(self) -> Array | None:
        """(m,) arc length at each of the curve's ``key_parameters`` (None for approximating curves)."""
        keys = getattr(self.curve, "key_parameters", None)
        if keys is None:
            return None
        lengths = np.asarray(self.s(np.asarray(keys, dtype=np.float64)), dtype=np.float64).reshape(-1)
        lengths = np.maximum.accumulate(lengths)  # equal keys: rounding must not make s decrease
        lengths.setflags(write=False)
        return lengths


def _finite(lengths: Array, seg: Array) -> None:
    """Stop the subdivision at the first non-finite length (it would halve forever): a TimingError naming the
    segment, which runs from key ``k`` to key ``k + 1`` of an interpolating curve."""
    bad = ~np.isfinite(lengths)
    if bad.any():
        k = int(seg[bad][0])
        raise TimingError(f"the speed is not finite on segment {k} (from key {k} to key {k + 1}): the key "
                          f"coordinates are too large for float64 arithmetic")


def _checked(values: float | Array, name: str, upper: float, tolerance: float) -> Array:
    """values as float64 in [0, upper], clipping rounding; a TimingError quoting the first value outside."""
    values = np.asarray(values, dtype=np.float64)
    slack = tolerance * max(upper, 1.0)
    bad = ~((values >= -slack) & (values <= upper + slack))
    if bad.any():
        raise TimingError(f"{name} must lie in [0, {upper:.12g}], got {float(values[bad].ravel()[0])!r}")
    return np.clip(values, 0.0, upper)
