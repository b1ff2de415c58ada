"""Least-squares smoothing of a captured sequence into a few keys of a C2 spline, over its own arc length.

The family is flythrough's ``natural`` spline (C2, uniform knots: key i at u = i / (N - 1), or i / N closed,
periodic). It interpolates its keys, so the keys the fit writes lie on the path the camera flies, the spec stays
editable key by key, and the other channels can sync to them (a B-spline's control points are off the path and
pass no key). A natural spline is linear in its keys, so its basis at any u is the curve made from the identity
matrix, and the fit is one linear least-squares problem ``A K ≈ X``.

Sample i sits at u_i = s_i / L, its arc length along the capture over the whole (closed: with the return), so
uneven capture speed (a pause, a quick pan) does not bunch the keys where the camera dawdled. In a dense noisy
capture the raw chord lengths measure mostly the noise (a step of 4 cm under 5 cm of jitter), so the chords
only start it: :func:`fit_path` then measures each sample's arc length along the fitted path, at its nearest
point within a key interval of where it was, and refits, :data:`REFINEMENTS` times (the classic parameter
correction). The fit is a pure function of the samples: the same file always gives the same keys, with no
running filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve

from flythrough.curves import make_curve
from flythrough.errors import InputError
from flythrough.timing import ArcLength

#: A capture is a loop when its last camera lies within this fraction of its path length of the first.
CLOSE_FRACTION = 0.02
#: The most keys --smoothing chooses.
MAX_SMOOTHING_KEYS = 400
#: Rounds of parameter correction after the chord-length start, and grid points per key interval they search.
REFINEMENTS = 3
GRID = 64
#: The capture orbits a point when every camera has it in front and the view axes miss it by this RMS angle.
ORBIT_DEGREES = 5.0


def arc_parameters(points: np.ndarray, *, closed: bool) -> np.ndarray:
    """u (M,) in [0, 1): each sample's cumulative chord length over the total (closed: with the return)."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(steps)])
    # the total is the cumsum's own last value (not steps.sum(), a pairwise sum that differs in the last
    # digits), so an open capture's last u is exactly 1
    total = cumulative[-1] + (np.linalg.norm(points[-1] - points[0]) if closed else 0.0)
    if not total > 0:
        raise InputError("every camera has the same position (a pan on the spot): there is no path to fit")
    return cumulative / total


def basis(u: np.ndarray, count: int, *, closed: bool) -> np.ndarray:
    """(M, count) weights of each key in the natural spline at u: the curve through the identity's rows."""
    return make_curve(np.eye(count), "natural", closed=closed)(u)


def minimum_keys(closed: bool) -> int:
    """The fewest keys a natural spline takes (a loop needs 3)."""
    return 3 if closed else 2


def fit_keys(values: np.ndarray, u: np.ndarray, count: int, *, closed: bool) -> np.ndarray:
    """Keys (count, dim) of the natural spline nearest ``values`` (M, dim) at ``u`` in least squares.

    By the normal equations and Cholesky (the basis is well conditioned where the samples cover every key
    interval: a few ms for hundreds of keys); where they do not, the Gram matrix is singular and the minimum-norm
    solution (SVD) is taken instead.
    """
    if not minimum_keys(closed) <= count <= len(values):
        raise InputError(f"--keys: expected {minimum_keys(closed)} to {len(values)} keys (no more than the "
                         f"{len(values)} cameras), got {count}")
    design = basis(u, count, closed=closed)
    gram = design.T @ design
    try:
        factor = cho_factor(gram)
        diagonal = np.abs(np.diag(factor[0]))
        if not diagonal.min() > 1e-5 * diagonal.max():  # condition number (at least) above 1e10
            raise LinAlgError("ill-conditioned")
        return cho_solve(factor, design.T @ values)
    except LinAlgError:
        solution, *_ = np.linalg.lstsq(design, values, rcond=None)
        return solution


def fit_path(points: np.ndarray, count: int, *, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Keys (count, 3) fitted to the captured positions (M, 3), and each sample's parameter u (M,).

    u starts as the chord-length fraction and is corrected :data:`REFINEMENTS` times to the arc-length
    fraction, along the fitted path, of the sample's nearest point (searched within one key interval of its u,
    so a path that crosses itself does not jump branches); open paths keep u increasing.
    """
    u = arc_parameters(points, closed=closed)
    intervals = count if closed else count - 1
    size = GRID * intervals
    grid = np.arange(size + 1) / size
    window = np.arange(-GRID, GRID + 1)
    for _ in range(REFINEMENTS):
        keys = fit_keys(points, u, count, closed=closed)
        curve = make_curve(keys, "natural", closed=closed)
        candidates = np.rint(u * size).astype(np.intp)[:, None] + window[None, :]
        candidates = candidates % size if closed else np.clip(candidates, 0, size)
        distance = np.linalg.norm(curve(grid)[candidates] - points[:, None, :], axis=2)
        nearest = grid[candidates[np.arange(len(points)), distance.argmin(axis=1)]]
        arc = ArcLength(curve)
        u = arc.s(nearest) / arc.length
        if not closed:
            u = np.maximum.accumulate(u)
    return fit_keys(points, u, count, closed=closed), u


def residuals(values: np.ndarray, u: np.ndarray, keys: np.ndarray, *, closed: bool) -> np.ndarray:
    """Distances (M,) from each sample to the fitted spline at its u."""
    return np.linalg.norm(basis(u, len(keys), closed=closed) @ keys - values, axis=1)


def keys_for_smoothing(points: np.ndarray, strength: float, *, closed: bool) -> int:
    """The fewest keys whose fit lies within ``strength`` RMS (scene units) of the captured positions, at most
    :data:`MAX_SMOOTHING_KEYS` (a strength below the capture's noise would otherwise ask for every camera).

    Doubling then bisection on the RMS (which falls, up to rounding, as keys are added): O(log M) fits.
    """
    most = min(len(points), MAX_SMOOTHING_KEYS)

    def rms(count: int) -> float:
        keys, u = fit_path(points, count, closed=closed)
        return float(np.sqrt(np.mean(residuals(points, u, keys, closed=closed) ** 2)))

    low, high = minimum_keys(closed), minimum_keys(closed)
    while rms(high) > strength:
        if high == most:
            return high
        low, high = high + 1, min(2 * high, most)
    while low < high:
        middle = (low + high) // 2
        if rms(middle) <= strength:
            high = middle
        else:
            low = middle + 1
    return high


def looks_closed(points: np.ndarray) -> bool:
    """The automatic loop rule: the last camera within :data:`CLOSE_FRACTION` of the path length of the first."""
    length = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    return bool(np.linalg.norm(points[-1] - points[0]) <= CLOSE_FRACTION * length)


@dataclass(frozen=True)
class Focus:
    """The point nearest every optical axis (gsplat's ``focus_point_fn``) and how well the axes meet there."""

    point: np.ndarray
    rms_degrees: float
    in_front: bool

    @property
    def orbits(self) -> bool:
        """The capture orbits the point: all cameras face it and miss it by at most ORBIT_DEGREES RMS."""
        return self.in_front and self.rms_degrees <= ORBIT_DEGREES


def focus(positions: np.ndarray, forward: np.ndarray) -> Focus:
    """Least-squares meeting point of the lines ``c_i + t f_i``; None-like (not orbiting) when they are parallel."""
    across = np.eye(3)[None] - forward[:, :, None] * forward[:, None, :]  # projectors onto each axis' normal
    system, right = across.sum(axis=0), np.einsum("nij,nj->i", across, positions)
    eigen = np.linalg.eigvalsh(system / len(positions))
    if eigen[0] < 1e-3:  # the axes are all but parallel: no point to orbit
        return Focus(point=np.zeros(3), rms_degrees=180.0, in_front=False)
    point = np.linalg.solve(system, right)
    towards = point - positions
    distance = np.linalg.norm(towards, axis=1)
    cosine = np.clip(np.einsum("ij,ij->i", towards, forward) / np.maximum(distance, 1e-300), -1.0, 1.0)
    angles = np.degrees(np.arccos(cosine))
    return Focus(point=point, rms_degrees=float(np.sqrt(np.mean(angles**2))), in_front=bool((cosine > 0).all()))
