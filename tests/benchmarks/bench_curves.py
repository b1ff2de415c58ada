"""Evaluation speed of the spline core against scipy's CubicSpline (run by `make bench`).

Times are the best of several repeats, measured in the same run, so the printed ratio is meaningful on a shared,
noisy machine. Goal (issue 2): every family within 1.5x of scipy's natural spline, or faster.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from timer import best_time

from flythrough.curves import FAMILIES, make_curve

N_KEYS = 100
N_SAMPLES = 10**6


def test_evaluation_against_scipy_cubic_spline(figures) -> None:
    rng = np.random.default_rng(1)
    keys = np.cumsum(rng.normal(size=(N_KEYS, 3)), axis=0)
    u = rng.random(N_SAMPLES)
    scipy_spline = CubicSpline(np.linspace(0, 1, N_KEYS), keys, bc_type="natural")
    baseline = best_time(lambda: scipy_spline(u))
    print(f"\n{N_KEYS} 3-D keys, {N_SAMPLES:.0e} parameters; scipy CubicSpline(natural): {baseline * 1e3:.1f} ms")
    print(f"{'family':<18} {'ms':>8} {'ratio to scipy':>15}")
    options = {"polynomial": {}, "least-squares": {"degree": 4}}
    worst = 0.0
    for kind in FAMILIES:
        points = keys
        if kind in ("bezier", "piecewise-cubic"):
            points = keys[:100]  # 3k + 1 = 100
        elif kind == "polynomial":
            points = keys[:6]  # a global polynomial through 100 keys is singular
        curve = make_curve(points, kind=kind, **options.get(kind, {}))
        elapsed = best_time(lambda curve=curve: curve(u))
        worst = max(worst, elapsed / baseline)
        print(f"{kind:<18} {elapsed * 1e3:8.1f} {elapsed / baseline:15.2f}")
    derivative = best_time(lambda: make_curve(keys, kind="natural").derivative(u, 1))
    scipy_derivative = best_time(lambda: scipy_spline(u, 1))
    print(f"natural d/du: {derivative * 1e3:.1f} ms, scipy {scipy_derivative * 1e3:.1f} ms, "
          f"ratio {derivative / scipy_derivative:.2f}")
    print(f"worst ratio {worst:.2f} (goal <= 1.5)")
    figures.add("curves: worst family time / scipy CubicSpline", worst, "x", goal="<= 1.5")
