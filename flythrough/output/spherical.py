"""Spherical-video metadata in an mp4: what makes a player show a 360° video as a sphere around the viewer.

ffmpeg writes the spherical boxes only from side data a decoder or a filter attached, which raw frames never
have, so they are written here, into the finished file, the way Google's spatial-media injector does:

- **Spherical Video V2** (``st3d`` and ``sv3d`` > ``svhd``, ``proj`` > ``prhd``, ``equi``), boxes of the video
  track's sample entry (``avc1``): read by YouTube, ExoPlayer, VLC and ffmpeg (ffmpeg 9 lists
  "Spherical Mapping: equirectangular" and "Stereo 3D: top and bottom" in the stream's side data).
- **Spherical Video V1** (RFC: an XML ``uuid`` box ``ffcc8263-f855-4a93-8814-587a02521fdd`` in the video
  ``trak``): what older players and the YouTube uploader of the time read.

Inserting boxes into ``moov`` moves everything after it; with ``+faststart`` the media data follows, so every
chunk offset (``stco``, ``co64``) of every track is shifted by the growth. :func:`read_spherical` parses them
back (:func:`write_spherical`'s inverse; the tests also ask ffmpeg, an independent reader).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from flythrough.errors import InputError, VideoError, quoted

SPHERICAL_UUID = bytes.fromhex("ffcc8263f8554a938814587a02521fdd")
STEREO_MODES = {"mono": 0, "top-bottom": 1, "left-right": 2}
_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl", b"sv3d", b"proj"}
_VISUAL_ENTRIES = {b"avc1", b"avc3", b"hvc1", b"hev1", b"vp09", b"av01", b"mp4v"}
_VISUAL_HEADER = 78  # bytes of a visual sample entry before its child boxes (ISO 14496-12, 12.1.3)
_SOFTWARE = "flythrough"


@dataclass
class _Box:
    """One box: its type, the bytes of its own fields before any child box, and its children (or None)."""

    kind: bytes
    head: bytes
    children: list[_Box] | None = field(default=None)

    def encode(self) -> bytes:
        body = self.head + b"".join(child.encode() for child in self.children or ())
        if len(body) + 8 > 0xFFFFFFFF:
            raise VideoError(f"an mp4 {self.kind.decode(errors='replace')} box over 4 GiB cannot be rewritten")
        return struct.pack(">I4s", len(body) + 8, self.kind) + body

    def child(self, kind: bytes) -> _Box | None:
        return next((c for c in self.children or () if c.kind == kind), None)


def _parse(data: bytes, start: int, end: int, parent: bytes = b"") -> list[_Box]:
    """The boxes of data[start:end], descending into the containers that lead to the video sample entry."""
    boxes, at = [], start
    while at < end:
        if end - at < 8:
            raise VideoError("the mp4 ends inside a box header")
        size, kind = struct.unpack(">I4s", data[at:at + 8])
        header = 8
        if size == 1:
            size, header = struct.unpack(">Q", data[at + 8:at + 16])[0], 16
        elif size == 0:
            size = end - at
        if size < header or at + size > end:
            raise VideoError(f"the mp4 box {kind!r} at byte {at} claims {size} bytes, past its parent's end")
        body_start, body_end = at + header, at + size
        if header == 16 and kind in _CONTAINERS | {b"stsd"}:
            raise VideoError(f"the mp4 box {kind!r} uses a 64-bit size; not rewritten")
        if kind in _CONTAINERS:
            boxes.append(_Box(kind, b"", _parse(data, body_start, body_end, kind)))
        elif kind == b"stsd":
            boxes.append(_Box(kind, data[body_start:body_start + 8], _parse(data, body_start + 8, body_end, kind)))
        elif parent == b"stsd" and kind in _VISUAL_ENTRIES:
            head = data[body_start:body_start + _VISUAL_HEADER]
            boxes.append(_Box(kind, head, _parse(data, body_start + _VISUAL_HEADER, body_end, kind)))
        else:
            boxes.append(_Box(kind, data[body_start:body_end]))
        at += size
    return boxes


def _top_level(data: bytes) -> list[tuple[bytes, int, int]]:
    """(type, start, end) of the file's top-level boxes."""
    spans, at = [], 0
    while at < len(data):
        size, kind = struct.unpack(">I4s", data[at:at + 8])
        if size == 1:
            size = struct.unpack(">Q", data[at + 8:at + 16])[0]
        elif size == 0:
            size = len(data) - at
        if size < 8 or at + size > len(data):
            raise VideoError(f"the mp4's top-level box {kind!r} at byte {at} claims {size} bytes")
        spans.append((kind, at, at + size))
        at += size
    return spans


def _video_track(moov: _Box) -> tuple[_Box, _Box]:
    """(trak, visual sample entry) of the movie's first video track."""
    for trak in moov.children:
        if trak.kind != b"trak":
            continue
        mdia = trak.child(b"mdia")
        handler = mdia.child(b"hdlr") if mdia else None
        if handler is None or handler.head[8:12] != b"vide":
            continue
        stsd = mdia.child(b"minf").child(b"stbl").child(b"stsd")
        entry = next((c for c in stsd.children if c.kind in _VISUAL_ENTRIES), None)
        if entry is not None:
            return trak, entry
    raise VideoError("the mp4 has no video track to mark as spherical")


def _full(kind: bytes, payload: bytes, children: list[_Box] | None = None) -> _Box:
    """A FullBox (version 0, flags 0)."""
    return _Box(kind, b"\0\0\0\0" + payload, children)


def _v2_boxes(projection: str, stereo: str) -> list[_Box]:
    if projection != "equirectangular":
        raise InputError(f"projection={projection!r}: only equirectangular spherical metadata is written")
    header = _full(b"svhd", _SOFTWARE.encode() + b"\0")
    pose = _full(b"prhd", struct.pack(">iii", 0, 0, 0))  # yaw, pitch, roll: 16.16 fixed point degrees
    bounds = _full(b"equi", struct.pack(">IIII", 0, 0, 0, 0))  # top, bottom, left, right: nothing cropped
    return [_full(b"st3d", bytes([STEREO_MODES[stereo]])),
            _Box(b"sv3d", b"", [header, _Box(b"proj", b"", [pose, bounds])])]


def _v1_box(projection: str, stereo: str) -> _Box:
    mode = {"mono": "mono", "top-bottom": "top-bottom", "left-right": "left-right"}[stereo]
    xml = ('<?xml version="1.0"?><rdf:SphericalVideo xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" '
           'xmlns:GSpherical="http://ns.google.com/videos/1.0/spherical/">'
           "<GSpherical:Spherical>true</GSpherical:Spherical><GSpherical:Stitched>true</GSpherical:Stitched>"
           f"<GSpherical:StitchingSoftware>{_SOFTWARE}</GSpherical:StitchingSoftware>"
           f"<GSpherical:ProjectionType>{projection}</GSpherical:ProjectionType>"
           f"<GSpherical:StereoMode>{mode}</GSpherical:StereoMode></rdf:SphericalVideo>")
    return _Box(b"uuid", SPHERICAL_UUID + xml.encode())


def _shift_offsets(box: _Box, delta: int) -> None:
    """Add ``delta`` to every chunk offset (stco, co64) below ``box``."""
    for child in box.children or ():
        if child.kind in (b"stco", b"co64"):
            count = struct.unpack(">I", child.head[4:8])[0]
            form = f">{count}I" if child.kind == b"stco" else f">{count}Q"
            width = 4 if child.kind == b"stco" else 8
            offsets = [value + delta for value in struct.unpack(form, child.head[8:8 + width * count])]
            if child.kind == b"stco" and max(offsets, default=0) > 0xFFFFFFFF:
                raise VideoError("the mp4's chunk offsets would pass 4 GiB; not rewritten")
            child.head = child.head[:8] + struct.pack(form, *offsets) + child.head[8 + width * count:]
        else:
            _shift_offsets(child, delta)


def write_spherical(path: Path | str, *, projection: str = "equirectangular", stereo: str = "mono",
                    versions: tuple[str, ...] = ("v1", "v2")) -> None:
    """Mark the mp4 at ``path`` (rewritten in place: call it on a file not yet under its final name) as a
    spherical video: ``stereo`` "mono", "top-bottom" (left eye on top) or "left-right"; metadata ``versions``."""
    if stereo not in STEREO_MODES:
        raise InputError(f"stereo={stereo!r}: expected one of {tuple(STEREO_MODES)}")
    path = Path(path)
    data = path.read_bytes()
    spans = _top_level(data)
    moov_span = next(((s, e) for kind, s, e in spans if kind == b"moov"), None)
    if moov_span is None:
        raise VideoError(f"{quoted(str(path))} has no moov box; not an mp4 ffmpeg finished")
    start, end = moov_span
    (moov,) = _parse(data, start, end)
    trak, entry = _video_track(moov)
    entry.children = [c for c in entry.children if c.kind not in (b"st3d", b"sv3d")]
    trak.children = [c for c in trak.children if not (c.kind == b"uuid" and c.head[:16] == SPHERICAL_UUID)]
    if "v2" in versions:
        entry.children += _v2_boxes(projection, stereo)
    if "v1" in versions:
        trak.children.append(_v1_box(projection, stereo))
    grown = len(moov.encode()) - (end - start)
    if any(kind == b"mdat" and s > start for kind, s, _ in spans):  # media after moov (faststart) moves
        _shift_offsets(moov, grown)
    path.write_bytes(data[:start] + moov.encode() + data[end:])


def read_spherical(path: Path | str) -> dict:
    """The spherical metadata of an mp4: ``{"v2": {"stereo", "projection", "source"} | None, "v1": {xml tags} |
    None}``."""
    data = Path(path).read_bytes()
    span = next(((s, e) for kind, s, e in _top_level(data) if kind == b"moov"), None)
    if span is None:
        raise VideoError(f"{quoted(str(path))} has no moov box")
    (moov,) = _parse(data, *span)
    trak, entry = _video_track(moov)
    found: dict = {"v1": None, "v2": None}
    st3d, sv3d = entry.child(b"st3d"), entry.child(b"sv3d")
    if sv3d is not None:
        modes = {value: name for name, value in STEREO_MODES.items()}
        proj = sv3d.child(b"proj")
        kinds = [c.kind.decode() for c in (proj.children if proj else ())]
        projection = "equirectangular" if "equi" in kinds else "cubemap" if "cbmp" in kinds else None
        header = sv3d.child(b"svhd")
        found["v2"] = {"stereo": modes.get(st3d.head[4]) if st3d else "mono", "projection": projection,
                       "source": header.head[4:].rstrip(b"\0").decode(errors="replace") if header else None}
    uuid = next((c for c in trak.children if c.kind == b"uuid" and c.head[:16] == SPHERICAL_UUID), None)
    if uuid is not None:
        import re

        xml = uuid.head[16:].decode(errors="replace")
        found["v1"] = dict(re.findall(r"<GSpherical:(\w+)>([^<]*)</GSpherical:\1>", xml))
    return found
