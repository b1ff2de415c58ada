"""One vectorised root finder for increasing functions, shared by the motion curves and the arc length.

Safeguarded Newton (``rtsafe`` of Numerical Recipes, vectorised): every sample keeps a bracket; a Newton step
that leaves it, or that did not halve the residual of the step before, is replaced by bisection. So zero
slopes (a clamped B-spline's ends, a cusp, the flat end of an ease curve) never divide by zero and never
diverge, and the iteration converges even where Newton alone would crawl.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from flythrough.errors import TimingError

#: Residual and slope of the function at x for the samples ``index``: ``fun(x, index) -> (value, slope)``.
Function = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

#: Iterations after which a sample stops; bisection alone reaches float64 resolution in fewer.
MAX_ITERATIONS = 80


def increasing_root(
    fun: Function,
    target: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    start: np.ndarray,
    *,
    ftol: float,
) -> np.ndarray:
    """x in [lo, hi] with ``fun(x) = target`` to ``ftol``, for fun non-decreasing and f(lo) <= target <= f(hi).

    target, lo, hi, start : (n,) float, one problem per sample; start is clipped into its bracket
    ftol : accepted |fun(x) - target|
    returns : (n,) float. Where fun has no exact root in float64 the bracket shrinks to adjacent floats.
    """
    target = np.array(target, dtype=np.float64)
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    x = np.clip(np.asarray(start, dtype=np.float64), lo, hi)
    previous = np.full(x.shape, np.inf)
    todo = np.arange(x.size)
    for _ in range(MAX_ITERATIONS):
        if todo.size == 0:
            break
        xi = x[todo]
        value, slope = fun(xi, todo)
        residual = value - target[todo]
        if not np.all(np.isfinite(residual)):
            first = int(todo[~np.isfinite(residual)][0])
            raise TimingError(f"the root finder met a non-finite value at sample {first} (x = {x[first]!r}, "
                              f"target {target[first]!r})")
        above = residual > 0
        hi[todo[above]] = xi[above]
        lo[todo[~above]] = xi[~above]
        lo_i, hi_i = lo[todo], hi[todo]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            newton = xi - residual / slope
        shrinking = np.abs(residual) <= 0.5 * previous[todo]
        use_newton = np.isfinite(newton) & (newton > lo_i) & (newton < hi_i) & shrinking
        step = np.where(use_newton, newton, 0.5 * (lo_i + hi_i))
        done = (np.abs(residual) <= ftol) | (hi_i - lo_i <= 2 * np.spacing(np.maximum(np.abs(hi_i), 1.0)))
        x[todo] = np.where(done, xi, step)
        previous[todo] = np.abs(residual)
        todo = todo[~done]
    return x
