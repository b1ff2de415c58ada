"""The documented bounds on input, checked before anything is allocated for it.

A spec or manifest from someone else may ask for anything; these bound what one run can be made to allocate
or compute, so a hostile or mistaken file gets a one-line error in well under a second instead of running out
of memory. They are far above what a real shot needs (see the README's "Limits" section).
"""

from __future__ import annotations

#: Frames in one shot (55 minutes at 30 fps). Bounds the pose arrays, the manifest and video/sheet listings.
MAX_FRAMES = 100_000
#: Keys in one channel of a spec.
MAX_KEYS = 10_000
#: Largest absolute coordinate of a key, in scene units: squares and products of coordinates, derivatives
#: and arc lengths stay far inside the float64 range (about 1.8e308), with digits to spare for the path.
MAX_COORDINATE = 1e12
#: Largest distance (clip planes, clearance, radius, aperture, focus): across the coordinate box, rounded up.
MAX_DISTANCE = 4e12
#: Smallest near clip plane, in scene units: a projection built from less loses every depth to rounding.
MIN_NEAR = 1e-6
#: Smallest field of view in degrees (a 36 arc-second telescope): a narrower one overflows the projection.
MIN_FOV = 0.01
#: Bytes of a spec file: 10 000 keys of full-precision floats take about 0.6 MB per channel.
MAX_SPEC_BYTES = 4 * 2**20
#: Nesting of tables and arrays in a spec (a key list is 2 deep, the deepest table 3).
MAX_SPEC_DEPTH = 16
#: Bytes of a manifest.json read back (a record per frame, about 400 bytes each, for MAX_FRAMES).
MAX_MANIFEST_BYTES = 128 * 2**20
#: Largest frame side in pixels (before supersampling; the GL framebuffer may allow less).
MAX_FRAME_SIDE = 16384
#: The triangle budget of a whole scene under ``render --draft`` when no --max-triangles is given.
DRAFT_TRIANGLES = 500_000
#: Cameras of one capture ``import`` reads (fitting keys to them takes about 11 KB a camera: 0.55 GB at most).
MAX_CAPTURE_CAMERAS = 50_000
#: Bytes of a capture's JSON file: MAX_CAPTURE_CAMERAS cameras at 1.3 KB each (a camera_path.json camera takes
#: about 330 bytes at full precision). Parsing takes about 5 times the file's size, so memory stays near 350 MB.
MAX_CAPTURE_JSON_BYTES = 64 * 2**20
#: Bytes of a COLMAP images.txt, read line by line (its 2-D point lines are skipped, never kept), and of a line.
MAX_COLMAP_BYTES = 16 * 2**30
MAX_COLMAP_LINE = 256 * 2**20
#: Bytes of a small state file read back from an output directory (a claim, the dataset state).
MAX_STATE_BYTES = 16 * 2**20
#: Bytes of all of one progress log read back by a resume (a line per frame and run, about 200 bytes each).
MAX_PROGRESS_BYTES = 256 * 2**20


def max_frame_bytes(width: int, height: int) -> int:
    """The largest PNG or .npy file a frame (or a pass) of ``width`` x ``height`` can be: 16 bytes a pixel
    (RGBA at 16 bits, float32 normals with a fourth channel to spare), its row filter bytes, zlib's stored
    blocks and a megabyte of headers and chunks. A file past this is not one flythrough wrote."""
    return 16 * (int(width) + 1) * int(height) + 2**20
#: Largest absolute vertex coordinate of a mesh, in scene units (after its node transforms): the bound of spec
#: coordinates, so distances, squares and the collision engine's arithmetic stay far inside float64.
MAX_MESH_COORDINATE = MAX_COORDINATE
#: Bytes of one file a mesh pulls in (a glTF buffer, an MTL, a texture).
MAX_ASSET_BYTES = 2**32
#: Pixels of one texture (8192 x 8192): a larger one is skipped with a warning (decoded it would take GBs).
MAX_TEXTURE_PIXELS = 8192 * 8192
#: Seed points of a nerfstudio set (--points): sampling takes about 70 bytes a point (300 million took 21 GB).
MAX_SEED_POINTS = 5_000_000
