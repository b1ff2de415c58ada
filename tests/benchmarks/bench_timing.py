"""Arc-length inverse u(s): flythrough against splines' UnitSpeedAdapter and a three.js-style table.

All three invert the same 3-D Catmull-Rom curve (the adapter wraps flythrough's own coefficients through
``splines.Monomial``, so the curves agree to rounding). Run by ``make bench``. Goal (issue 3): at least 100x
faster than UnitSpeedAdapter with an error no larger than its error, and a speed deviation <= 1e-6 where
the 200-chord table shows several percent.

Errors are measured with an independent ruler: scipy ``quad`` on |c'(u)|. The adapter needs about 20 ms
per value (QUADPACK inside bisection, in Python), so it runs on windows of consecutive values out of the
10^4 and its time is scaled to 10^4; the deviations are taken inside the same windows for every method.
"""

from __future__ import annotations

import time

import numpy as np
import splines
from scipy.integrate import quad
from timer import best_time

from flythrough.curves import make_curve
from flythrough.timing import ArcLength

N_VALUES = 10**4
WINDOWS, WINDOW = 6, 40  # the adapter's share: 6 windows of 40 consecutive values
CHORDS = 200  # three.js Curve.arcLengthDivisions


def chord_table_inverse(curve, d: np.ndarray) -> np.ndarray:
    """three.js ``getUtoTmapping``: 200 chords, binary search, linear interpolation in the chord table."""
    u = np.linspace(0.0, 1.0, CHORDS + 1)
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve(u), axis=0), axis=1))])
    target = d * lengths[-1]
    i = np.clip(np.searchsorted(lengths, target, side="right") - 1, 0, CHORDS - 1)
    fraction = (target - lengths[i]) / (lengths[i + 1] - lengths[i])
    return (i + fraction) / CHORDS


class QuadRuler:
    """s(u) by QUADPACK on |c'(u)|: whole segments once, then the partial one per value."""

    def __init__(self, curve) -> None:
        self.curve = curve
        self.S = curve.segments
        whole = [self._quad(k / self.S, (k + 1) / self.S) for k in range(self.S)]
        self.starts = np.concatenate([[0.0], np.cumsum(whole)])

    def _quad(self, a: float, b: float) -> float:
        speed = lambda x: float(np.linalg.norm(self.curve.derivative(x, 1)))  # noqa: E731
        return quad(speed, a, b, epsabs=0.0, epsrel=1e-13, limit=200)[0]

    def __call__(self, u: np.ndarray) -> np.ndarray:
        k = np.minimum((u * self.S).astype(int), self.S - 1)
        return np.array([self.starts[j] + self._quad(j / self.S, x) for j, x in zip(k, u, strict=True)])


def test_inverse_against_unit_speed_adapter_and_chord_table(figures) -> None:
    rng = np.random.default_rng(3)
    keys = np.cumsum(rng.normal(size=(12, 3)) * [3.0, 2.0, 1.0], axis=0)
    curve = make_curve(keys, kind="catmull-rom")
    ruler = QuadRuler(curve)
    length = ruler.starts[-1]
    d = (np.arange(N_VALUES) + 0.5) / N_VALUES
    s = d * length
    starts = np.linspace(0, N_VALUES - WINDOW, WINDOWS).astype(int)
    window = (starts[:, None] + np.arange(WINDOW)).ravel()

    build = best_time(lambda: ArcLength(curve))
    arc = ArcLength(curve)
    ours = best_time(lambda: arc.u(s))
    table = best_time(lambda: chord_table_inverse(curve, d))
    grid = np.linspace(0.0, 1.0, curve.segments + 1)
    adapter = splines.UnitSpeedAdapter(splines.Monomial([c[::-1] for c in curve.coefficients], grid=grid))
    start = time.perf_counter()
    adapter_u = np.array([adapter._s2t(x) for x in s[window] * (adapter.grid[-1] / length)])
    adapter_time = (time.perf_counter() - start) * N_VALUES / window.size

    results = {
        "flythrough ArcLength.u": (build + ours, arc.u(s[window])),
        "splines UnitSpeedAdapter": (adapter_time, adapter_u),
        f"three.js {CHORDS}-chord table": (table, chord_table_inverse(curve, d[window])),
    }
    print(f"\n12 3-D keys, Catmull-Rom, length {length:.6f}; u(s) for {N_VALUES} values of s "
          f"(errors by scipy quad on {window.size} of them, in {WINDOWS} windows of {WINDOW} consecutive)")
    print(f"{'method':<26} {'ms / 1e4':>10} {'ratio':>9} {'max |s(u)-s|/L':>15} {'max |ds/mean-1|':>16}")
    for name, (elapsed, u) in results.items():
        measured = ruler(u).reshape(WINDOWS, WINDOW)
        error = np.max(np.abs(measured - s[window].reshape(WINDOWS, WINDOW))) / length
        steps = np.diff(measured, axis=1)
        deviation = np.max(np.abs(steps / (length / N_VALUES) - 1.0))
        print(f"{name:<26} {elapsed * 1e3:10.2f} {elapsed / results['flythrough ArcLength.u'][0]:9.3g} "
              f"{error:15.2e} {deviation:16.2e}")
    whole = np.diff(arc.s(arc.u(s))) / (length / N_VALUES) - 1.0
    print(f"flythrough over all {N_VALUES} values (ruler ArcLength.s): max |ds/mean-1| {np.max(np.abs(whole)):.2e}; "
          f"table build {build * 1e3:.2f} ms (included above)")
    print("goal: >= 100x faster than UnitSpeedAdapter, error <= its error, deviation <= 1e-6")
    speedup = results["splines UnitSpeedAdapter"][0] / results["flythrough ArcLength.u"][0]
    figures.add("timing: ArcLength.u speed-up over splines UnitSpeedAdapter", speedup, "x", goal=">= 100")
