"""The counts a mesh or point-cloud file declares in its header, checked against the file's size before a
native reader (trimesh's PLY parser, laspy, lazrs) allocates for them.

A header is a promise the file has to keep: a PLY of N binary vertices of k bytes holds at least N * k bytes, a
LAS file's variable-length records fit between its header and its points, and an uncompressed LAS holds every
point record it counts. A file whose header promises more than it can hold is refused, naming the field,
before anything is allocated: a reader trusting it loops past the end of the file or asks for gigabytes.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

from flythrough.errors import SceneError, quoted

#: How much larger than its file a LAZ's point records may be once decompressed (LASzip compresses about 5-10x).
LAZ_RATIO = 64
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def check_header(path: Path, suffix: str) -> None:
    """SceneError when the header of a PLY, LAS or LAZ file declares more than the file can hold."""
    if suffix == "ply":
        _check_ply(Path(path))
    elif suffix in ("las", "laz"):
        _check_las(Path(path))


def _refuse(path: Path, kind: str, reason: str) -> SceneError:
    return SceneError(f"mesh {quoted(str(path))}: not a readable {kind} file ({reason})")


def _check_ply(path: Path) -> None:
    """Every element's count times its smallest record (binary: the sum of its properties, a list counting its
    length byte only; ASCII: two bytes a value) fits in the bytes after the header."""
    size = os.path.getsize(path)
    with open(path, "rb") as stream:
        if stream.readline(16).strip() != b"ply":
            return
        binary, elements = False, []
        for _ in range(10_000):
            line = stream.readline(4096)
            words = line.split()
            if not line or not words:
                if not line:
                    raise _refuse(path, "PLY", "its header has no end_header line")
                continue
            if words[0] == b"end_header":
                break
            if words[0] == b"format" and len(words) > 1:
                binary = words[1] != b"ascii"
            elif words[0] == b"element" and len(words) == 3:
                if not words[2].isdigit() or len(words[2]) > 18:
                    raise _refuse(path, "PLY", f"element {words[1].decode(errors='replace')!r} has count "
                                               f"{words[2][:40].decode(errors='replace')!r}")
                elements.append([words[1].decode(errors="replace"), int(words[2]), 0])
            elif words[0] == b"property" and elements and len(words) >= 3:
                kind = words[2 if words[1] == b"list" else 1].decode(errors="replace")
                elements[-1][2] += _PLY_SIZES.get(kind, 1) if binary else 2
        else:
            raise _refuse(path, "PLY", "its header is longer than 10 000 lines")
        body = size - stream.tell()
    for name, count, record in elements:
        if count * max(record, 1) > body:
            raise _refuse(path, "PLY", f"its header declares {count} {name} records of at least {max(record, 1)} "
                                       f"bytes, more than the {body} bytes the file holds")


def _check_las(path: Path) -> None:
    """The LAS/LAZ public header block: its VLRs fit before the points, its EVLRs in the file, its point records in
    the file (LAZ: within :data:`LAZ_RATIO` times it) and a LAZ chunk table has no more chunks than points."""
    size = os.path.getsize(path)
    with open(path, "rb") as stream:
        head = stream.read(375)
        if len(head) < 227 or head[:4] != b"LASF":
            raise _refuse(path, "LAS/LAZ", "no LAS header")
        minor = head[25]
        header_size, to_points, vlrs = struct.unpack_from("<HII", head, 94)
        point_format, record_length, legacy_count = struct.unpack_from("<BHI", head, 104)
        count = legacy_count
        evlr_start = evlrs = 0
        if minor >= 4 and len(head) >= 255:
            evlr_start, evlrs, count64 = struct.unpack_from("<QIQ", head, 235)
            count = count64 or legacy_count
        if not header_size <= to_points <= size:
            raise _refuse(path, "LAS/LAZ", f"its points start at byte {to_points}, outside the file's {size} bytes "
                                           f"after a {header_size}-byte header")
        if vlrs * 54 > to_points - header_size:
            raise _refuse(path, "LAS/LAZ", f"its header declares {vlrs} variable-length records, more than fit in the "
                                           f"{to_points - header_size} bytes before the points")
        if evlrs and (evlr_start > size or evlrs * 60 > size - evlr_start):
            raise _refuse(path, "LAS/LAZ", f"its header declares {evlrs} extended records past the end of the file")
        data = size - to_points
        compressed = bool(point_format & 0xC0)
        if count and record_length == 0:
            raise _refuse(path, "LAS/LAZ", "its point records are 0 bytes long")
        if count * record_length > (LAZ_RATIO * data if compressed else data):
            raise _refuse(path, "LAS/LAZ", f"its header declares {count} points of {record_length} bytes, more than "
                                           f"the {data} bytes of point data can hold")
        if compressed and data >= 8:
            stream.seek(to_points)
            (table,) = struct.unpack("<q", stream.read(8))
            if table == -1 and size >= 8:  # written streaming: the table's offset is in the file's last 8 bytes
                stream.seek(size - 8)
                (table,) = struct.unpack("<q", stream.read(8))
            if to_points + 8 <= table <= size - 8:
                stream.seek(table)
                _, chunks = struct.unpack("<II", stream.read(8))
                if chunks > count + 1:
                    raise _refuse(path, "LAS/LAZ", f"its chunk table declares {chunks} chunks for {count} points")
