"""A tiny stand-in for Blender's ``bpy`` and ``mathutils`` that records what a script does, for testing the
exported Blender script without Blender. It behaves as Blender does where the script depends on it: setting
``matrix_world`` decomposes into location, quaternion (sign as Blender's ``to_quaternion`` picks it, w >= 0) and
scale (all three negated for a mirror), ``angle_y`` sets the lens from the sensor height (Blender's 24 mm
default), ``keyframe_insert`` keys the value (of a dotted path too: ``"dof.focus_distance"``). ``bpy.log``
lists, in order, the objects linked, the scene and render settings made, the keys inserted and the frame_set
calls."""

from __future__ import annotations

import functools
import math
import types

import numpy as np
from scipy.spatial.transform import Rotation


class Matrix:
    def __init__(self, rows):
        self.array = np.array(rows, dtype=np.float64)


class Quaternion:
    def __init__(self, wxyz):
        self.wxyz = np.array(wxyz, dtype=np.float64)

    def copy(self) -> Quaternion:
        return Quaternion(self.wxyz)

    def make_compatible(self, other: Quaternion) -> None:
        if float(self.wxyz @ other.wxyz) < 0:
            self.wxyz = -self.wxyz


class Recorder:
    """Attributes set on it are kept; ``keyframe_insert`` records (data_path, frame, value) and adds a key point
    (interpolation "BEZIER", Blender's default) to the fcurve of that path in ``animation_data.action.fcurves``
    (the pre-4.4 layout; a ``layers`` attribute is absent)."""

    def __init__(self, **values):
        self.__dict__.update(values)
        self.keys: list[tuple[str, int, object]] = []
        self.animation_data = None

    def keyframe_insert(self, data_path: str, frame: int) -> None:
        if LOG is not None:
            LOG.append(("key", self.name, data_path, frame))
        value = functools.reduce(getattr, data_path.split("."), self)
        self.keys.append((data_path, frame, value.wxyz.copy() if isinstance(value, Quaternion) else
                          np.array(value, dtype=np.float64).copy()))
        if self.animation_data is None:
            self.animation_data = types.SimpleNamespace(action=types.SimpleNamespace(fcurves=[]))
        curves = self.animation_data.action.fcurves
        curve = next((c for c in curves if c.data_path == data_path), None)
        if curve is None:
            curve = types.SimpleNamespace(data_path=data_path, keyframe_points=[])
            curves.append(curve)
        curve.keyframe_points.append(types.SimpleNamespace(co=(frame, value), interpolation="BEZIER"))

    def interpolations(self) -> set[str]:
        """The interpolation of every key inserted."""
        if self.animation_data is None:
            return set()
        return {p.interpolation for c in self.animation_data.action.fcurves for p in c.keyframe_points}


class CameraData(Recorder):
    """A camera's data: its lens, sensor and depth of field (Blender's defaults)."""

    sensor_height = 24.0

    def __init__(self, **values):
        super().__init__(**values)
        self.dof = types.SimpleNamespace(use_dof=False, focus_distance=10.0, aperture_fstop=2.8)

    @property
    def angle_y(self) -> float:
        return 2 * math.atan(self.sensor_height / 2 / self.lens)

    @angle_y.setter
    def angle_y(self, value: float) -> None:
        self.lens = self.sensor_height / 2 / math.tan(value / 2)


class Settings(Recorder):
    """The scene and its render settings: every attribute set is logged as ("set", name)."""

    def __setattr__(self, name: str, value: object) -> None:
        if LOG is not None and name not in ("keys", "animation_data"):
            LOG.append(("set", name))
        super().__setattr__(name, value)


class BlenderObject(Recorder):
    """A camera object, or an empty (``data`` None)."""

    scale = np.ones(3)

    @property
    def matrix_world(self) -> Matrix:
        matrix = np.eye(4)
        w, x, y, z = self.rotation_quaternion.wxyz
        matrix[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix() * self.scale
        matrix[:3, 3] = self.location
        return Matrix(matrix)

    @matrix_world.setter
    def matrix_world(self, matrix: Matrix) -> None:
        linear = matrix.array[:3, :3]
        scale = np.linalg.norm(linear, axis=0) * (1.0 if np.linalg.det(linear) > 0 else -1.0)
        x, y, z, w = Rotation.from_matrix(linear / scale).as_quat()
        quat = np.array([w, x, y, z])
        self.rotation_quaternion = Quaternion(quat if w >= 0 else -quat)
        self.location = matrix.array[:3, 3].copy()
        self.scale = scale


LOG: list | None = None


def modules(existing: tuple[str, ...] = ()) -> tuple[types.ModuleType, types.ModuleType]:
    """Fresh ``bpy`` and ``mathutils`` modules, the scene holding an empty of each ``existing`` name (as if
    imported); ``bpy.log`` records what the script does, in order."""
    global LOG
    bpy = types.ModuleType("bpy")
    mathutils = types.ModuleType("mathutils")
    mathutils.Matrix, mathutils.Quaternion = Matrix, Quaternion
    bpy.log = LOG = []
    scene = Settings(render=Settings(), camera=None)
    scene.collection = types.SimpleNamespace(objects=types.SimpleNamespace(link=lambda o: bpy.log.append(("link", o))))
    scene.frame_set = lambda frame: bpy.log.append(("frame_set", frame))
    bpy.context = types.SimpleNamespace(scene=scene)
    bpy.created = {}
    bpy.objects = {name: BlenderObject(name=name, data=None) for name in existing}

    def new(kind):
        def make(name, *args):
            made = CameraData(name=name, lens=50.0) if kind == "camera" else BlenderObject(name=name, data=args[0])
            if kind == "object" and args[0] is not None:
                bpy.created[kind] = made  # the camera object
            elif kind == "object":
                bpy.objects[name] = made
            else:
                bpy.created[kind] = made
            return made
        return types.SimpleNamespace(new=make, get=bpy.objects.get)

    bpy.data = types.SimpleNamespace(cameras=new("camera"), objects=new("object"))
    return bpy, mathutils
