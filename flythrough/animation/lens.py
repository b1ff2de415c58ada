"""The lens: what a camera projects (:class:`Lens`), the closed forms of every projection, and the thin lens.

Camera space is OpenGL's (x right, y up, the camera looks along -z); pixel coordinates (u, v) run from the
frame's top-left corner, u right and v down, pixel (i, j) has its centre at (i + 0.5, j + 0.5), and the
principal point is the frame's centre (w / 2, h / 2). With (x', y') = (x / -z, -y / -z) (OpenCV's axes):

- **perspective**: ``u = w/2 + f x_d``, ``v = h/2 + f y_d``, ``f = (h/2) / tan(fov/2)``; (x_d, y_d) is (x', y')
  through OpenCV's Brown-Conrady model ``distortion = [k1, k2, p1, p2]`` (``cv2.projectPoints``), or (x', y').
- **fisheye**: equidistant (OpenCV's fisheye model, nerfstudio's "fisheye"): θ the angle from the view axis,
  ``θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)``, the pixel ``f θ_d`` from the centre along the direction's
  azimuth, ``f = (h/2) / (fisheye_fov/2)``: the circle of ``fisheye_fov`` is as tall as the frame. Pixels beyond
  it see nothing (black, transparent with alpha), as behind a circular fisheye.
- **equirectangular**: the full sphere, forward at the centre and up at the top: longitude ``λ = atan2(x, -z)``,
  latitude ``φ = asin(y)``; ``u = w (λ/2π + 1/2)``, ``v = h (1/2 - φ/π)``. ``stereo = "top-bottom"``: the left
  eye's panorama above the right eye's, each w x h/2, omni-directional stereo (:mod:`flythrough.render.projection`).
- **orthographic**: ``u = w/2 + x h / H``, ``v = h/2 - y h / H`` with H the ``ortho_height`` in scene units.

Panoramas and distorted perspectives are rendered as pinhole views (cube faces, one oversized frame) and
resampled per pixel by :mod:`flythrough.render.projection`; this module only says where each direction lands.

The thin lens: a lens sample moves the camera by ``(x, y)`` (scene units, along its right and up axes) on the
aperture disc without turning it, and shears its frustum so that the plane at the focus distance F projects
exactly where the pinhole camera at the disc's centre sees it: ``P[0, 2] = -P[0, 0] x / F`` (and likewise for
y). Points on that plane land on the same pixel for every lens sample, so it stays exactly sharp; a point at
depth d spreads over the circle of confusion ``A |d - F| / d`` (scene units on the focus plane, A the aperture
diameter). A sub-pixel offset shears the frustum by that many pixels as well. Projections are OpenGL's (clip
space [-1, 1]), matching pyrender's ``PerspectiveCamera`` for a centred lens and no offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flythrough.errors import InputError
from flythrough.limits import MAX_FRAME_SIDE

#: Millimetres per scene unit when an aperture is given as an f-stop (the scene is taken to be in metres).
MM_PER_UNIT = 1000.0
PROJECTIONS = ("perspective", "orthographic", "equirectangular", "fisheye")
#: Largest fisheye field of view, degrees.
MAX_FISHEYE_FOV = 220.0
_NEWTON_STEPS = 20

#: (6, 3, 3) face-to-camera rotations of the cube faces (columns: the face's right, up, back): front (-z),
#: right (+x), back (+z), left (-x), up (+y), down (-y). Each face looks along minus its third column.
CUBE_FACES = np.array([
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    [[0, 0, -1], [0, 1, 0], [1, 0, 0]],
    [[-1, 0, 0], [0, 1, 0], [0, 0, -1]],
    [[0, 0, 1], [0, 1, 0], [-1, 0, 0]],
    [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
    [[1, 0, 0], [0, 0, 1], [0, -1, 0]],
], dtype=np.float64)


@dataclass(frozen=True)
class Lens:
    """What a camera projects (plain, hashable values; per-frame fields such as the fov live in the poses).

    projection : one of :data:`PROJECTIONS`; distortion : perspective [k1, k2, p1, p2] or fisheye [k1, k2, k3, k4],
    None for none; fisheye_fov : degrees; stereo : None or "top-bottom" (equirectangular only); ipd : the
    interpupillary distance of the stereo pair, scene units.
    """

    projection: str = "perspective"
    distortion: tuple[float, float, float, float] | None = None
    fisheye_fov: float = 180.0
    stereo: str | None = None
    ipd: float = 0.0

    def __post_init__(self) -> None:
        if self.projection not in PROJECTIONS:
            raise ValueError(f"projection={self.projection!r}: expected one of {PROJECTIONS}")
        if self.distortion is not None and len(self.distortion) != 4:
            raise ValueError(f"distortion={self.distortion!r}: expected 4 coefficients")
        if self.stereo not in (None, "top-bottom") or (self.stereo and self.projection != "equirectangular"):
            raise ValueError(f"stereo={self.stereo!r}: only 'top-bottom', with an equirectangular projection")

    @property
    def pinhole(self) -> bool:
        """A plain perspective camera (rendered directly, as before camera models)."""
        return self.projection == "perspective" and not any(self.distortion or ())

    @property
    def resampled(self) -> bool:
        """Whether frames are resampled from pinhole views (panoramas, a distorted perspective)."""
        return not self.pinhole and self.projection != "orthographic"

    @property
    def panoramic(self) -> bool:
        return self.projection in ("equirectangular", "fisheye")

    @property
    def eyes(self) -> int:
        return 2 if self.stereo else 1

    def eye_size(self, width: int, height: int) -> tuple[int, int]:
        """(w, h) of one eye's image in a frame of width x height (top-bottom stereo: half the height)."""
        return width, height // self.eyes

    @property
    def spec_field(self) -> tuple[str, str]:
        """(field, as written): the ``[camera]`` field that makes this lens more than a plain pinhole, for the
        messages of consumers that cannot honour it (``("camera.distortion", "distortion = [...]")``)."""
        if self.projection == "perspective":
            return "camera.distortion", f"distortion = {list(self.distortion or ())}"
        return "camera.projection", f"projection = {self.projection!r}"

    def describe(self) -> dict | None:
        """The lens as plain data for a manifest (None for a plain perspective camera, whose manifests stay as
        they were)."""
        if self.pinhole:
            return None
        data: dict = {"projection": self.projection}
        if self.distortion is not None:
            data["distortion"] = list(self.distortion)
        if self.projection == "fisheye":
            data["fisheye_fov"] = self.fisheye_fov
        if self.stereo:
            data |= {"stereo": self.stereo, "ipd": self.ipd}
        return data


#: The plain perspective camera: a pinhole without distortion (every shot before camera models).
PINHOLE = Lens()


def lens_of(camera: object) -> Lens:
    """The :class:`Lens` of a spec's ``[camera]`` section (:class:`flythrough.spec.camera.Camera`)."""
    distortion = None if camera.distortion is None else tuple(float(k) for k in camera.distortion)
    return Lens(projection=camera.projection, distortion=distortion, fisheye_fov=float(camera.fisheye_fov or 180.0),
                stereo=camera.stereo, ipd=camera.interpupillary)


def focal_length(lens: Lens, height: int, fov: float | None = None) -> float:
    """Pixels per unit of x' (perspective, from the vertical ``fov`` in degrees) or per radian (fisheye)."""
    if lens.projection == "fisheye":
        return 0.5 * height / math.radians(lens.fisheye_fov / 2.0)
    return 0.5 * height / math.tan(math.radians(fov) / 2.0)


def face_size(lens: Lens, width: int, height: int) -> int:
    """N, the pixels across a cube face's 90°: as fine as the frame's finest angle between pixels (w / π for an
    equirectangular frame; a fisheye's focal length times the steepest slope of its distortion, times 2)."""
    if lens.projection == "equirectangular":
        return math.ceil(width / math.pi)
    theta = np.linspace(0.0, math.radians(lens.fisheye_fov / 2.0), 512)
    slope = np.ones_like(theta)
    if lens.distortion:
        k1, k2, k3, k4 = lens.distortion
        t2 = theta * theta
        slope = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
    n = 2.0 * focal_length(lens, height) * float(slope.max())
    if not n <= MAX_FRAME_SIDE:  # a derived size: the distortion's slope can ask for any number of pixels
        raise InputError(f"camera.distortion {list(lens.distortion or ())}: a {lens.fisheye_fov:g}-degree fisheye "
                         f"of {width}x{height} pixels would need cube faces of {n:.4g} pixels a side, more than "
                         f"{MAX_FRAME_SIDE}")
    return math.ceil(n)


def equivalent_fov(lens: Lens, fov: np.ndarray) -> np.ndarray:
    """The vertical fov (degrees) of the pinhole with this lens's focal length (for an f-stop's aperture)."""
    if lens.projection != "fisheye":
        return np.asarray(fov, dtype=np.float64)
    return np.full(np.shape(fov), 2.0 * math.degrees(math.atan(math.radians(lens.fisheye_fov / 2.0))))


# -- distortion models ---------------------------------------------------------------------------------------


def brown_conrady(xy: np.ndarray, coefficients: tuple[float, ...]) -> np.ndarray:
    """(..., 2) OpenCV's distortion of normalised points (x', y') with [k1, k2, p1, p2]."""
    k1, k2, p1, p2 = coefficients
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + k2 * r2)
    return np.stack([x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                     y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y], axis=-1)


def brown_conrady_jacobian(xy: np.ndarray, coefficients: tuple[float, ...]) -> np.ndarray:
    """(..., 2, 2) the derivative of :func:`brown_conrady` at (x', y')."""
    k1, k2, p1, p2 = coefficients
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + k2 * r2)
    slope = 2.0 * (k1 + 2.0 * k2 * r2)  # d radial / d(x) = slope x
    cross = slope * x * y + 2 * p1 * x + 2 * p2 * y
    return np.stack([np.stack([radial + slope * x * x + 2 * p1 * y + 6 * p2 * x, cross], axis=-1),
                     np.stack([cross, radial + slope * y * y + 6 * p1 * y + 2 * p2 * x], axis=-1)], axis=-2)


def undistort(distorted: np.ndarray, coefficients: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(points (..., 2), valid (...)): the (x', y') that :func:`brown_conrady` takes to ``distorted``, by Newton's
    method; invalid where it does not converge to 1e-10 or the model folds there (a non-positive Jacobian)."""
    target = np.asarray(distorted, dtype=np.float64)
    xy = target.copy()
    for _ in range(_NEWTON_STEPS):
        jacobian = brown_conrady_jacobian(xy, coefficients)
        residual = brown_conrady(xy, coefficients) - target
        if not np.abs(residual).max(initial=0.0) > 1e-14:  # converged (or NaN, reported below)
            break
        det = jacobian[..., 0, 0] * jacobian[..., 1, 1] - jacobian[..., 0, 1] * jacobian[..., 1, 0]
        safe = np.where(np.abs(det) > 1e-12, det, 1.0)
        step_x = (jacobian[..., 1, 1] * residual[..., 0] - jacobian[..., 0, 1] * residual[..., 1]) / safe
        step_y = (jacobian[..., 0, 0] * residual[..., 1] - jacobian[..., 1, 0] * residual[..., 0]) / safe
        xy = xy - np.stack([step_x, step_y], axis=-1)
    jacobian = brown_conrady_jacobian(xy, coefficients)
    det = jacobian[..., 0, 0] * jacobian[..., 1, 1] - jacobian[..., 0, 1] * jacobian[..., 1, 0]
    error = np.linalg.norm(brown_conrady(xy, coefficients) - target, axis=-1)
    return xy, np.isfinite(error) & (error < 1e-10) & (det > 0) & (jacobian[..., 0, 0] > 0)


def fisheye_theta_d(theta: np.ndarray, coefficients: tuple[float, ...] | None) -> np.ndarray:
    """OpenCV's fisheye distortion of angles θ (radians): θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)."""
    if not coefficients:
        return theta
    k1, k2, k3, k4 = coefficients
    t2 = theta * theta
    return theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))


def fisheye_theta(theta_d: np.ndarray, coefficients: tuple[float, ...] | None) -> tuple[np.ndarray, np.ndarray]:
    """(θ, valid): the angles whose :func:`fisheye_theta_d` is ``theta_d``, by Newton's method; invalid where it
    does not converge (beyond the model's reach it diverges, silently) or the model turns back (a non-positive
    slope)."""
    theta_d = np.asarray(theta_d, dtype=np.float64)
    if not coefficients:
        return theta_d, np.isfinite(theta_d)
    k1, k2, k3, k4 = coefficients
    theta = theta_d.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(_NEWTON_STEPS):
            t2 = theta * theta
            slope = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
            residual = fisheye_theta_d(theta, coefficients) - theta_d
            if not np.abs(residual).max(initial=0.0) > 1e-14:
                break
            theta = theta - residual / np.where(slope > 1e-9, slope, 1e-9)
        t2 = theta * theta
        slope = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        error = np.abs(fisheye_theta_d(theta, coefficients) - theta_d)
        return theta, np.isfinite(error) & (error < 1e-10) & (slope > 0) & (theta >= 0)


# -- closed forms: directions <-> pixels ------------------------------------------------------------------------


def project(lens: Lens, directions: np.ndarray, *, width: int, height: int,
            fov: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(uv (..., 2), valid (...)): where camera-space directions (..., 3) land in one eye's image of width x
    height pixels (``fov``: vertical degrees, perspective only); invalid: behind a perspective camera, or
    outside a fisheye's circle."""
    d = np.asarray(directions, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    centre = np.array([width / 2.0, height / 2.0])
    if lens.projection == "equirectangular":
        longitude = np.arctan2(x, -z)
        latitude = np.arctan2(y, np.hypot(x, z))
        uv = np.stack([width * (longitude / (2 * np.pi) + 0.5), height * (0.5 - latitude / np.pi)], axis=-1)
        return uv, np.isfinite(uv).all(axis=-1)
    if lens.projection == "fisheye":
        rho = np.hypot(x, y)
        theta = np.arctan2(rho, -z)
        radius = focal_length(lens, height) * fisheye_theta_d(theta, lens.distortion)
        safe = np.where(rho > 0, rho, 1.0)
        uv = centre + radius[..., None] * np.stack([x / safe, -y / safe], axis=-1)
        return uv, theta <= math.radians(lens.fisheye_fov / 2.0) + 1e-12
    if lens.projection != "perspective":
        raise ValueError(f"project: {lens.projection} cameras project positions, not directions")
    ahead = -z > 0
    safe = np.where(ahead, -z, 1.0)
    xy = np.stack([x / safe, -y / safe], axis=-1)
    if lens.distortion is not None:
        xy = brown_conrady(xy, lens.distortion)
    return centre + focal_length(lens, height, fov) * xy, ahead


def rays(lens: Lens, uv: np.ndarray, *, width: int, height: int,
         fov: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(directions (..., 3), valid (...)): the unit camera-space direction each pixel coordinate (..., 2) of one
    eye's image sees (the inverse of :func:`project`); invalid where the pixel sees nothing (its direction then
    the view axis)."""
    uv = np.asarray(uv, dtype=np.float64)
    if lens.projection == "equirectangular":
        longitude = (uv[..., 0] / width - 0.5) * 2 * np.pi
        latitude = (0.5 - uv[..., 1] / height) * np.pi
        c = np.cos(latitude)
        d = np.stack([c * np.sin(longitude), np.sin(latitude), -c * np.cos(longitude)], axis=-1)
        return d, np.ones(d.shape[:-1], dtype=bool)
    offset = uv - np.array([width / 2.0, height / 2.0])
    if lens.projection == "fisheye":
        theta, valid = fisheye_theta(np.hypot(offset[..., 0], offset[..., 1]) / focal_length(lens, height),
                                     lens.distortion)
        valid &= (theta <= math.radians(lens.fisheye_fov / 2.0)) & (theta <= np.pi)
        theta = np.where(valid, theta, 0.0)  # the view axis where the pixel sees nothing
        radius = np.hypot(offset[..., 0], offset[..., 1])
        safe = np.where(radius > 0, radius, 1.0)
        s = np.sin(theta)
        return np.stack([s * offset[..., 0] / safe, -s * offset[..., 1] / safe, -np.cos(theta)], axis=-1), valid
    if lens.projection != "perspective":
        raise ValueError(f"rays: {lens.projection} cameras have parallel rays")
    xy = offset / focal_length(lens, height, fov)
    valid = np.ones(xy.shape[:-1], dtype=bool)
    if lens.distortion is not None:
        xy, valid = undistort(xy, lens.distortion)
    d = np.stack([xy[..., 0], -xy[..., 1], -np.ones(xy.shape[:-1])], axis=-1)
    d = np.where(valid[..., None], d, np.array([0.0, 0.0, -1.0]))  # a diverged inverse (NaN): the view axis
    return d / np.linalg.norm(d, axis=-1, keepdims=True), valid


# -- projection matrices --------------------------------------------------------------------------------------


def projections(
    fov: np.ndarray,
    *,
    width: int,
    height: int,
    near: float,
    far: float,
    lens: np.ndarray | None = None,
    focus: np.ndarray | None = None,
    jitter: np.ndarray | None = None,
    aspect: float | None = None,
) -> np.ndarray:
    """(K, 4, 4) perspective projection matrices of K samples.

    fov : (K,) vertical field of view, degrees; width, height : pixels (aspect: width / height unless given)
    near, far : clip planes, scene units; focus : (K,) focus distances along the view axis
    lens : (K, 2) camera offsets on the aperture (right, up), scene units; or (K, 3) offsets in the view's own
    axes (a cube face's), whose focus plane is then the one at ``focus`` along that view's axis
    jitter : (K, 2) sub-pixel offsets (right, down) in pixels: the pixel centre samples the scene there
    """
    fov = np.atleast_1d(np.asarray(fov, dtype=np.float64))
    tangent = np.tan(np.radians(fov) / 2.0)
    matrix = np.zeros((len(fov), 4, 4))
    matrix[:, 0, 0] = 1.0 / ((width / height if aspect is None else aspect) * tangent)
    matrix[:, 1, 1] = 1.0 / tangent
    matrix[:, 2, 2] = (far + near) / (near - far)
    matrix[:, 2, 3] = 2.0 * far * near / (near - far)
    matrix[:, 3, 2] = -1.0
    if lens is not None:
        offset = np.asarray(lens, dtype=np.float64)
        focus = np.asarray(focus, dtype=np.float64)
        shift = offset[:, :2] / focus[:, None]
        if offset.shape[1] == 3:  # the view's own focus plane stays put: scale by (F + o_z) / F, then shear
            scale = (focus + offset[:, 2]) / focus
            matrix[:, 0, 0] *= scale
            matrix[:, 1, 1] *= scale
            shift = shift / scale[:, None]
        matrix[:, 0, 2] -= matrix[:, 0, 0] * shift[:, 0]
        matrix[:, 1, 2] -= matrix[:, 1, 1] * shift[:, 1]
    if jitter is not None:
        jitter = np.asarray(jitter, dtype=np.float64)
        matrix[:, 0, 2] += 2.0 * jitter[:, 0] / width
        matrix[:, 1, 2] -= 2.0 * jitter[:, 1] / height
    return matrix


def orthographic_projections(
    ortho_height: np.ndarray, *, width: int, height: int, near: float, far: float, jitter: np.ndarray | None = None,
) -> np.ndarray:
    """(K, 4, 4) orthographic projection matrices: the frame's height spans ``ortho_height`` (K,) scene units,
    its width as much more as the frame is wider; jitter (K, 2) sub-pixel offsets (right, down) in pixels."""
    span = np.atleast_1d(np.asarray(ortho_height, dtype=np.float64))
    matrix = np.zeros((len(span), 4, 4))
    matrix[:, 0, 0] = 2.0 / (span * width / height)
    matrix[:, 1, 1] = 2.0 / span
    matrix[:, 2, 2] = -2.0 / (far - near)
    matrix[:, 2, 3] = -(far + near) / (far - near)
    matrix[:, 3, 3] = 1.0
    if jitter is not None:
        jitter = np.asarray(jitter, dtype=np.float64)
        matrix[:, 0, 3] -= 2.0 * jitter[:, 0] / width
        matrix[:, 1, 3] += 2.0 * jitter[:, 1] / height
    return matrix


def aperture_from_f_stop(fov: np.ndarray, f_stop: float, sensor_height: float) -> np.ndarray:
    """Aperture diameters (scene units, taken as metres) of a lens at ``f_stop`` whose focal length gives the
    vertical ``fov`` (degrees) on a sensor ``sensor_height`` mm tall: ``f = h / (2 tan(fov / 2))``, ``A = f / N``."""
    focal = sensor_height / (2.0 * np.tan(np.radians(np.asarray(fov, dtype=np.float64)) / 2.0))
    return focal / f_stop / MM_PER_UNIT


def circle_of_confusion(depth: np.ndarray, *, aperture: float, focus: float, fov: float, height: int) -> np.ndarray:
    """Blur circle diameters in pixels of points at ``depth`` (along the view axis, scene units) through a thin
    lens of diameter ``aperture`` focused at ``focus``, on an image ``height`` pixels tall with vertical ``fov``."""
    depth = np.asarray(depth, dtype=np.float64)
    pixels_per_unit = height / (2.0 * focus * np.tan(np.radians(fov) / 2.0))  # on the focus plane
    return aperture * np.abs(depth - focus) / depth * pixels_per_unit
