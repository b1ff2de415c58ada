"""Measurements on curves shared by the curve tests: jumps of derivatives at the joins."""

from __future__ import annotations

import numpy as np

from flythrough.curves import Curve


def _derivative_coefficients(curve: Curve, order: int) -> np.ndarray:
    c = curve.coefficients
    for _ in range(order):
        c = c[:, 1:] * np.arange(1, c.shape[1])[None, :, None]
    return c


def _scale(curve: Curve, order: int) -> float:
    """Size of the order-th derivative over the whole curve, the yardstick for rounding at the joins."""
    return max(float(np.abs(_derivative_coefficients(curve, order)).max()), float(np.abs(curve.points).max()), 1.0)


def join_values(curve: Curve, order: int) -> tuple[np.ndarray, np.ndarray]:
    """The order-th derivative (local t) at the end of each segment and at the start of the next.

    returns : two (J, dim) arrays, J joins (closed curves include the seam), computed from the coefficients.
    """
    c = _derivative_coefficients(curve, order)
    ends = c.sum(axis=1)  # t = 1
    starts = c[:, 0]  # t = 0
    if curve.closed:
        return ends, np.roll(starts, -1, axis=0)
    return ends[:-1], starts[1:]


def relative_jump(curve: Curve, order: int) -> float:
    """Largest jump of the order-th derivative at a join, relative to the derivative's scale on the curve."""
    left, right = join_values(curve, order)
    if left.size == 0:
        return 0.0
    return float(np.abs(left - right).max() / _scale(curve, order))


def tangent_angle(curve: Curve) -> float:
    """Largest angle (radians) between the tangent directions left and right of a join (G1 defect).

    Joins where a tangent vanishes (a cusp: the direction is undefined) are left out.
    """
    left, right = join_values(curve, 1)
    lengths = np.linalg.norm(left, axis=1) * np.linalg.norm(right, axis=1)
    defined = np.sqrt(lengths) > 1e-6 * _scale(curve, 1)
    if not defined.any():
        return 0.0
    cos = np.einsum("ij,ij->i", left[defined], right[defined]) / lengths[defined]
    return float(np.arccos(np.clip(cos, -1.0, 1.0)).max())
