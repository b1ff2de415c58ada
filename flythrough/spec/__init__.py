"""The shot file: TOML -> one validated, frozen, typed :class:`Shot`, every problem reported at once.

One TOML file describes one shot. Paths in it are relative to the file. :func:`load_spec` reports every
problem in the file in a single :class:`~flythrough.errors.SpecError`, each naming its field path
(``path.position.keys[3]``) and what was expected; unknown fields get a "did you mean".

Fields (the defaults apply when a field is left out)::

    [scene]                     what is filmed; give mesh or builtin
    mesh        str             mesh, scene or point-cloud file (.ply .obj .glb .gltf .stl .off .las .laz),
                                relative to the spec
    builtin     str             name of a built-in procedural scene instead of a mesh (e.g. "gallery")
    background  [r, g, b]       clear colour, floats in [0, 1]                        default [0.18, 0.2, 0.24]
    ambient     float           ambient light level in [0, 1]                               default 0.3
    lights      bool            add the default light rig when the scene brings none        default true
    up          [x, y, z]       world up; Z-up scenes set [0, 0, 1]                     default [0, 1, 0]
    point_size  float           point clouds: diameter of a point in output pixels          default 2
    point_size_world float      point clouds: diameter in scene units instead (not with point_size)

    [output]                    the frames
    width       int             pixels                                                      default 1280
    height      int             pixels                                                      default 720
    fps         float           frames per second                                           default 30
    duration    float           seconds; or frames (not both). Default: the last position key time
    frames      int             frame count N; duration is then N / fps
    dir         str             output folder, relative to the spec            default "renders/<spec stem>"
    pattern     str             frame file name, str.format with index     default "frame_{index:06d}.png"

    [camera]
    fov         float           vertical field of view in degrees (0, 180), unless [path.fov] default 50
    near, far   float           clip planes; left out: automatic from the scene bounds and the
                                camera's clearance per frame (near never cuts geometry open)
    clearance   float           distance to keep from every surface (scene units); closer is
                                reported like a collision                                   default 0 (off)
    shutter     float           fraction of the frame interval the shutter is open, centred on the
                                frame's time (0.5 = 180-degree shutter); 0 = no motion blur  default 0
    motion_samples int          sub-frame times per frame when shutter > 0                  default 8
    aperture    float           lens aperture diameter in scene units; 0 = pinhole           default 0
    f_stop      float           instead of aperture: focal length (from the fov and sensor_height) / f_stop,
                                the scene taken to be in metres
    sensor_height float         sensor height in mm, for f_stop                             default 24
    focus       "look_at" | float   focus distance: the look-at point's distance, or a number in scene
                                units; [path.focus] keys instead for a focus pull        default "look_at"
    lens_samples int            aperture samples per frame when the aperture is open        default 16

    [path]                      the camera's motion
    closed      bool            a loop: the path returns to its first key                   default false
    timing      str | [[t, d]]  "constant" (even speed), an easing name ("ease-in-out", ...),
                                "cubic-bezier(x1, y1, x2, y2)", or distance-time keys [[t, d], ...] with
                                t and d normalised to [0, 1]; with position times it eases each
                                key-to-key interval on its own; "parametric": uniform in the
                                spline's parameter (nerfstudio's viewer's pacing)      default "constant"
    sync        str             "keys": every channel passes its key i when the position passes key i;
                                "independent": each channel runs over the whole shot on its own timing
                                                                                           default "keys"
    look        str             "ahead": look along the path (the default when neither look_at nor
                                target is given)
    look_ahead  float           with look = "ahead": look at the path point this distance ahead,
                                0 looks along the tangent                                   default 0
    target      [x, y, z]       a fixed point to look at (instead of look_at keys), or "object:NAME":
                                the moving origin of an [[objects]] entry
    follow      str             an [[objects]] name: the position keys are in that object's frame
                                (+z its forward, +y its up, +x = y × z its left), so the camera rides
                                with it; one position key is then a fixed offset
    follow_rotation bool        with follow: turn with the object too (false: only move with it)
                                                                                           default true
    max_turn_rate float         degrees per second the view direction may turn at most; faster
                                frames are problems judged by collisions (as the scene checks:
                                by default validate exits 2, render refuses) unless retime
    retime      bool            re-pace the shot so the view never turns faster than max_turn_rate:
                                slower there, faster elsewhere (up to 2x) to keep the duration, which
                                grows only when that cannot pay for it                  default false
    collisions  str             "error": crossing a surface or being inside a closed mesh stops
                                validate (exit 2) and render; "warn": reported; "allow": silent
                                                                                          default "error"
    sampler     str             views for a training set instead of a path: "sphere" (a
                                Fibonacci lattice around target) or "random" (uniform in box),
                                every view looking at target; no position keys then
    count       int             with sampler: how many views (one frame each)
    seed        int             with sampler: the lattice's turn, radii and box draws   default 0
    radius      float | [a, b]  sampler = "sphere": distance from target, or a range
    hemisphere  bool            sampler = "sphere": only the half above target         default false
    box         [[x, y, z], [x, y, z]]  sampler = "random": the box's min and max corners

    [path.position]             required (unless a sampler). Every channel table has these fields:
    kind        str             curve family: linear, polynomial, piecewise-cubic, bezier, bspline,
                                natural, catmull-rom, kochanek-bartels, least-squares default "catmull-rom"
    keys        list            position, look_at, up: [[x, y, z], ...]; roll, fov: [a, b, ...]
    times       [float]         seconds at which each key is passed, increasing from 0 (closed paths
                                give one more: the return to key 0); position only, unless sync is
                                "independent". With times, equal consecutive position keys are a hold:
                                the position stays put while the other channels keep moving
    timing      as [path]       this channel's own timing; only with sync = "independent"
    <option>    ...             the family's options, e.g. alpha (catmull-rom), tension, bias,
                                continuity (kochanek-bartels), degree (least-squares), ends (bspline)

    [path.look_at]              points the camera looks at (p + forward); relative_to = "NAME"
                                gives them in the frame of an [[objects]] entry
    [path.up]                   up points: the camera's up is the direction from the position to them
                                (p + up); default: the world up of [scene]
    [path.roll]                 roll in degrees about the view direction, positive banks right
    [path.fov]                  vertical field of view keys in degrees
    [path.focus]                focus distance keys in scene units (a rack focus), like roll and fov
    [path.orientation]          instead of look_at/target/look: the camera's orientation per key
    keys        list            unit quaternions [[w, x, y, z], ...] (camera-to-world), or
                                [[yaw, pitch, roll], ...] degrees: yaw about the scene's up (positive
                                turns left), then pitch (positive looks up), then roll about the view
                                (positive banks right), from the camera looking along up × +X
                                (-Z for a +Y up, +Y for a +Z up) with the scene's up
    tension     float | [float] Kochanek-Bartels tension in [-1, 1], 0 is Catmull-Rom   default 0

    [[objects]]                 an animated scene node or added mesh file: see flythrough/spec/objects.py

With ``sync = "keys"`` a channel gives one key per position key, or a single key (held constant).
Field names follow the issue's proposal; ``look``/``look_ahead``/``target`` sit in ``[path]`` because
they choose between channels rather than configure one.

This docstring is the one field reference (the README's "Every field" block mirrors it). The package holds one
module per section (:mod:`~flythrough.spec.scene`, :mod:`~flythrough.spec.output`, :mod:`~flythrough.spec.camera`,
:mod:`~flythrough.spec.path`, :mod:`~flythrough.spec.objects`), the keyed channels they share
(:mod:`~flythrough.spec.channels`), the shared field types (:mod:`~flythrough.spec.fields`), the wording of
problems (:mod:`~flythrough.spec.messages`) and the whole file (:mod:`~flythrough.spec.shot`).
"""

from flythrough.spec.camera import Camera
from flythrough.spec.channels import Channel, LookAtChannel, PointChannel, ScalarChannel
from flythrough.spec.objects import ScaleChannel, SceneObject
from flythrough.spec.output import Output
from flythrough.spec.path import CameraPath, OrientationChannel
from flythrough.spec.scene import BUILTIN_SCENES, Scene
from flythrough.spec.shot import Shot, load_spec, parse_spec

__all__ = [
    "BUILTIN_SCENES",
    "Camera",
    "CameraPath",
    "Channel",
    "LookAtChannel",
    "OrientationChannel",
    "Output",
    "PointChannel",
    "ScalarChannel",
    "ScaleChannel",
    "Scene",
    "SceneObject",
    "Shot",
    "load_spec",
    "parse_spec",
]
