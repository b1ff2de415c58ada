"""A C1 spline of unit quaternions: Kochanek-Bartels (tension) tangents in the cumulative Bézier form.

Keys are unit quaternions [w, x, y, z]; each is first flipped to the hemisphere of the one before (q and -q
are one rotation), so every segment takes the shorter arc. The segment from q_k to q_k+1 is the cumulative
cubic Bézier of Kim, Kim and Shin (SIGGRAPH 1995) on the sphere::

    q(t) = q_k · exp(w1 β1(t)) · exp(w2 β2(t)) · exp(w3 β3(t)),
    β1 = 1 - (1 - t)^3,  β2 = 3t^2 - 2t^3,  β3 = t^3  (the cumulative Bernstein basis)

with w1 = v_k / 3, w3 = v_k+1 / 3 and w2 the log from q_k exp(w1) to q_k+1 exp(-w3). v_k is the key's tangent
in its own frame: (1 - tension) times the mean of log(q_k-1⁻¹ q_k) and log(q_k⁻¹ q_k+1), Catmull-Rom at
tension 0, the reflected neighbour at open ends, as the position's Kochanek-Bartels family. At t = 0 only β1
moves (β1' = 3, β2' = β3' = 0) and at t = 1 only β3, so the body angular velocity leaving a key equals the one
arriving (C1), and q(0), q(1) are the keys themselves. Unlike SQUAD it needs no auxiliary points and unlike
De Casteljau slerps its derivative at the keys is exact by construction.

``exp(v) = [cos|v|, sin|v| v/|v|]`` rotates by 2|v| about v; ``log`` is its inverse on w >= 0.
The global parameter u spreads evenly over the segments (key k at u = k / S), as for every curve.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from flythrough.errors import CurveError

#: How far from unit length a key may be (rounding in a file) before it is an error rather than normalised.
UNIT_TOLERANCE = 1e-6


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternion arrays (..., 4), [w, x, y, z]."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    return np.concatenate([aw * bw - np.sum(av * bv, axis=-1, keepdims=True),
                           aw * bv + bw * av + np.cross(av, bv)], axis=-1)


def conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of unit quaternions (..., 4)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) from vectors (..., 3): angle |v| (half the rotation), axis v / |v|."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    sinc = np.where(angle > 1e-8, np.sin(angle) / np.where(angle > 0, angle, 1.0), 1.0 - angle**2 / 6.0)
    return np.concatenate([np.cos(angle), sinc * v], axis=-1)


def log(q: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) with exp(log(q)) = ±q for unit q (..., 4): the shorter of q and -q is taken."""
    q = np.where(q[..., :1] < 0, -q, q)
    sine = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = np.arctan2(sine, q[..., :1])
    scale = np.where(sine > 1e-8, angle / np.where(sine > 0, sine, 1.0), 1.0 + sine**2 / 6.0)
    return scale * q[..., 1:]


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), w >= 0, of rotation matrices (..., 3, 3) (Shepperd's stable branch choice)."""
    m = np.asarray(matrix, dtype=np.float64)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = np.stack([
        np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
                 axis=-1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - trace, m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0]], axis=-1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - trace,
                  m[..., 1, 2] + m[..., 2, 1]], axis=-1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 + 2 * m[..., 2, 2] - trace], axis=-1),
    ], axis=-2)  # row j is 4 q_j q (j = w, x, y, z): take the row with the largest diagonal entry
    diagonal = np.stack([1 + trace, 1 + 2 * m[..., 0, 0] - trace, 1 + 2 * m[..., 1, 1] - trace,
                         1 + 2 * m[..., 2, 2] - trace], axis=-1)
    best = np.take_along_axis(candidates, np.argmax(diagonal, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    q = best / np.linalg.norm(best, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def unit_keys(keys: object) -> np.ndarray:
    """Keys as an (n, 4) array of unit quaternions; a key off unit length by more than UNIT_TOLERANCE is an error."""
    array = np.asarray(keys, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 4 or not np.isfinite(array).all():
        raise CurveError(f"quaternion keys must be an (n, 4) array of finite [w, x, y, z], got shape {array.shape}")
    norm = np.linalg.norm(array, axis=1)
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise CurveError(f"quaternion key {i} {array[i].tolist()} has norm {norm[i]:.9g}; expected a unit "
                         f"quaternion (norm 1 within {UNIT_TOLERANCE:g})")
    return array / norm[:, None]


def shortest_arcs(keys: np.ndarray) -> np.ndarray:
    """Keys with each flipped (q -> -q, the same rotation) to the hemisphere of the one before."""
    keys = np.array(keys, dtype=np.float64)
    for i in range(1, len(keys)):
        if np.dot(keys[i], keys[i - 1]) < 0:
            keys[i] = -keys[i]
    return keys


def segment_of(u: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Segment index k (N,) and local parameter t (N,) in [0, 1] of spline parameters u (any shape, flattened)
    in [0, 1] over ``segments`` equal segments; CurveError outside [0, 1]."""
    if u.size and not (u.min() >= -1e-12 and u.max() <= 1.0 + 1e-12):
        raise CurveError(f"quaternion spline parameter u must lie in [0, 1], got {u.min()!r}..{u.max()!r}")
    scaled = np.clip(u, 0.0, 1.0).ravel() * segments
    k = np.minimum(scaled.astype(np.intp), segments - 1)
    return k, scaled - k


class QuaternionSpline:
    """Unit quaternions over u in [0, 1] through n keys; closed: n segments, the last back to key 0.

    keys : (n, 4) unit quaternions [w, x, y, z]; tension : scalar or (n,) in [-1, 1], 0 is Catmull-Rom
    """

    def __init__(self, keys: object, *, closed: bool = False, tension: float | object = 0.0) -> None:
        q = shortest_arcs(unit_keys(keys))
        n = len(q)
        if n < (3 if closed else 2):
            raise CurveError(f"a {'closed ' if closed else ''}quaternion spline needs at least "
                             f"{3 if closed else 2} keys, got {n}")
        tension = np.broadcast_to(np.asarray(tension, dtype=np.float64), (n,)) if np.ndim(tension) == 0 else \
            np.asarray(tension, dtype=np.float64)
        if tension.shape != (n,) or (np.abs(tension) > 1).any() or not np.isfinite(tension).all():
            raise CurveError(f"quaternion spline: tension must be a number or one per key, each in [-1, 1], got "
                             f"{np.asarray(tension).tolist()}")
        ends = np.concatenate([q, q[:1]]) if closed else q
        if closed and np.dot(ends[-1], ends[-2]) < 0:
            ends[-1] = -ends[-1]  # the return to key 0 takes the shorter arc too
        steps = log(multiply(conjugate(ends[:-1]), ends[1:]))  # (S, 3): key k to key k + 1 in k's frame
        if closed:
            arriving, leaving = np.roll(steps, 1, axis=0), steps
        else:
            arriving = np.concatenate([steps[:1], steps])  # reflected neighbour at the first key
            leaving = np.concatenate([steps, steps[-1:]])  # and at the last
        tangent = (1.0 - tension)[:, None] * 0.5 * (arriving + leaving)  # (n, 3)
        start, stop = ends[:-1], ends[1:]
        w1 = tangent[:len(start)] / 3.0
        w3 = tangent[(np.arange(len(start)) + 1) % n] / 3.0
        inner = multiply(conjugate(multiply(start, exp(w1))), multiply(stop, exp(-w3)))
        self.keys = q
        self.closed = closed
        self.segments = len(start)
        self.key_parameters = np.arange(self.segments + 1) / self.segments
        self._start, self._stop = start, stop
        self._w = np.stack([w1, log(inner), w3], axis=1)  # (S, 3, 3)
        self._sign = np.where(inner[:, :1] < 0, -1.0, 1.0)  # log took -inner: the product ends at -stop

    def __call__(self, u: float | np.ndarray) -> np.ndarray:
        """Unit quaternions (..., 4) at parameters u (...), signs continuous with the keys."""
        u = np.asarray(u, dtype=np.float64)
        k, t = segment_of(u, self.segments)
        t = t[:, None]
        beta = np.concatenate([1 - (1 - t) ** 3, 3 * t**2 - 2 * t**3, t**3], axis=1)  # (N, 3)
        w = self._w[k]
        q = self._start[k]
        for j in range(3):
            q = multiply(q, exp(w[:, j] * beta[:, j : j + 1]))
        guide = (1 - t) * self._start[k] + t * self._stop[k]
        q = np.where(np.sum(q * guide, axis=1, keepdims=True) < 0, -q, q)
        return q.reshape(*u.shape, 4)

    def matrices(self, u: float | np.ndarray) -> np.ndarray:
        """Rotation matrices (..., 3, 3) at parameters u."""
        return to_matrix(self(u))


def _power(q: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """q ** alpha for unit quaternions (..., 4) as the ``splines`` package takes it: exp(alpha log q) with the
    angle acos(w) in [0, pi] (no shorter-arc flip), q itself where |w| >= 1."""
    w = np.clip(q[..., :1], -1.0, 1.0)
    half = np.arccos(w)
    sine = np.sqrt(np.maximum(1.0 - w * w, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(sine > 0, q[..., 1:] / np.where(sine > 0, sine, 1.0), 0.0)
    powered = exp(np.asarray(alpha)[..., None] * half * axis) if np.ndim(alpha) else exp(alpha * half * axis)
    return np.where(np.abs(q[..., :1]) >= 1.0, q, powered)


def _slerp(one: np.ndarray, two: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(two one⁻¹)^t one, arrays (..., 4) and t (...,): the ``splines`` package's slerp, in the global frame."""
    return multiply(_power(multiply(two, conjugate(one)), t), one)


class SlerpSpline:
    """The ``splines`` package's Kochanek-Bartels rotation spline (``splines.quaternion.KochanekBartels`` with
    ``tcb=(tension, 0, 0)``, uniform grid), as nerfstudio's viewer interpolates its keyframes.

    Cubic Bézier segments evaluated by De Casteljau's algorithm with slerps; the control quaternions are
    exp(±ω/3) q_k with ω = (1 - tension) / 2 · (log(q_k q_k-1⁻¹) + log(q_k+1 q_k⁻¹)), relative rotations taken in
    the global frame. Open ends are the package's "natural" ones (the second control point half way from the
    end key to its neighbour key); two keys are a plain slerp paced as a cubic. Keys are canonicalised as the
    package does (each to the hemisphere of the one before, the first to w >= 0).
    """

    def __init__(self, keys: object, *, closed: bool = False, tension: float = 0.0) -> None:
        q = unit_keys(keys)
        n = len(q)
        if n < (3 if closed else 2):
            raise CurveError(f"a {'closed ' if closed else ''}quaternion spline needs at least "
                             f"{3 if closed else 2} keys, got {n}")
        tension = float(np.asarray(tension, dtype=np.float64).reshape(-1)[0]) if np.ndim(tension) == 0 else None
        if tension is None or not -1.0 <= tension <= 1.0:
            raise CurveError("quaternion spline (slerp form): expected one tension in [-1, 1]")
        chain = np.concatenate([q, q[:1]]) if closed else q.copy()
        previous = np.array([1.0, 0.0, 0.0, 0.0])
        for i in range(len(chain)):  # splines.quaternion.canonicalized
            if np.dot(previous, chain[i]) < 0:
                chain[i] = -chain[i]
            previous = chain[i]
        if closed:
            before = chain[-2] if np.dot(chain[-2], chain[0]) >= 0 else -chain[-2]
            after = chain[1] if np.dot(chain[-1], chain[1]) >= 0 else -chain[1]
            extended = np.concatenate([before[None], chain, after[None]])
        else:
            extended = chain
        weight = 1.0 - tension

        def controls(q_1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            omega = weight * (self._log(multiply(q0, conjugate(q_1))) + self._log(multiply(q1, conjugate(q0)))) / 2
            return multiply(exp(-omega / 3), q0), multiply(exp(omega / 3), q0)

        if not closed and n == 2:
            offset = _power(multiply(chain[1], conjugate(chain[0])), 1.0 / 3.0)
            segments = np.stack([chain[0], multiply(offset, chain[0]), multiply(conjugate(offset), chain[1]),
                                 chain[1]])[None]
        else:
            inner = extended[1:-1]
            before, after = controls(extended[:-2], inner, extended[2:])
            if closed:  # segment k: q_k, after_k, before_k+1, q_k+1 over the chain's n + 1 entries
                segments = np.stack([inner[:-1], after[:-1], before[1:], inner[1:]], axis=1)
            else:
                first = _slerp(chain[0], chain[1], np.array(0.5))
                last = _slerp(chain[-1], chain[-2], np.array(0.5))
                starts = np.concatenate([chain[:1], inner])
                leaving = np.concatenate([first[None], after])
                arriving = np.concatenate([before, last[None]])
                stops = np.concatenate([inner, chain[-1:]])
                segments = np.stack([starts, leaving, arriving, stops], axis=1)
        self.closed = closed
        self.segments = len(segments)
        self.key_parameters = np.arange(self.segments + 1) / self.segments
        self._controls = segments  # (S, 4, 4)

    @staticmethod
    def _log(q: np.ndarray) -> np.ndarray:
        """The ``splines`` log map: half-angle acos(w) times the axis, no flip."""
        w = np.clip(q[..., :1], -1.0, 1.0)
        sine = np.sqrt(np.maximum(1.0 - w * w, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(w >= 1.0, 0.0, np.arccos(w) * q[..., 1:] / np.where(sine > 0, sine, 1.0))

    def __call__(self, u: float | np.ndarray) -> np.ndarray:
        """Unit quaternions (..., 4) at parameters u (...) in [0, 1]."""
        u = np.asarray(u, dtype=np.float64)
        k, t = segment_of(u, self.segments)
        points = list(np.moveaxis(self._controls[k], 1, 0))  # 4 x (N, 4)
        while len(points) > 2:
            points = [_slerp(a, b, t) for a, b in pairwise(points)]
        return _slerp(points[0], points[1], t).reshape(*u.shape, 4)

    def matrices(self, u: float | np.ndarray) -> np.ndarray:
        """Rotation matrices (..., 3, 3) at parameters u."""
        q = self(u)
        return to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))
