"""The frame-name pattern, checked once for the spec, the renderer and every manifest read back.

A pattern is literal text with ``{index}`` fields, each plain (``{index}``) or zero-padded to a width
(``{index:06d}``). Nothing else of ``str.format``'s mini-language is allowed (no ``{index:c}``, no fill or
alignment, no attribute access), so every name the pattern gives is the literal text with decimal digits in
it. Checking the literal text therefore checks every frame's name: no folder separator, no NUL byte, not
hidden, a ``.png`` file, and (at the shot's last frame) at most 255 bytes.
"""

from __future__ import annotations

import os
import re
import string

from flythrough.errors import InputError, quoted

#: The longest pattern accepted, in characters.
MAX_PATTERN_LENGTH = 200
#: The widest zero-padding accepted (``{index:020d}``).
MAX_WIDTH = 20
_NAME_MAX = 255
_SPEC = re.compile(r"^(?:0(?P<width>[1-9]\d?)d?|d)?$")
DEFAULT_PATTERN = "frame_{index:06d}.png"
#: Depth maps: z along the view axis, or the distance along each pixel's ray.
DEPTH_KINDS = ("z", "ray")


def check_pattern(pattern: object, *, count: int | None = None, suffixes: tuple[str, ...] = (".png",)) -> str:
    """``pattern`` when it names one plain file per frame index, else InputError saying what is expected.

    count : the shot's frame count; the name of its last frame must fit a file name (255 bytes). None: the
    largest frame count a shot may have (:data:`flythrough.limits.MAX_FRAMES`).
    suffixes : the file extensions allowed (lower case).
    """
    from flythrough.limits import MAX_FRAMES

    if not isinstance(pattern, str):
        raise InputError(f"expected a frame pattern string like {DEFAULT_PATTERN!r}, got {quoted(pattern)}")
    if len(pattern) > MAX_PATTERN_LENGTH:
        raise InputError(f"expected a frame pattern of at most {MAX_PATTERN_LENGTH} characters, got "
                         f"{len(pattern)}: {quoted(pattern)}")
    if "\x00" in pattern:
        raise InputError(f"expected a frame pattern without NUL bytes, got {quoted(pattern)}")
    try:
        pieces = list(string.Formatter().parse(pattern))
    except ValueError as error:
        raise InputError(f"expected a str.format frame pattern ({error}), got {quoted(pattern)}") from None
    literal, fields = "", 0
    for text, field, spec, conversion in pieces:
        literal += text
        if field is None:
            continue
        if field != "index" or conversion is not None or not _SPEC.match(spec or ""):
            shown = "{" + field + (f"!{conversion}" if conversion else "") + (f":{spec}" if spec else "") + "}"
            raise InputError(f"expected only {{index}} or zero-padded {{index:0Nd}} fields (N at most {MAX_WIDTH}) "
                             f"in the frame pattern, got {quoted(shown)} in {quoted(pattern)}")
        width = _SPEC.match(spec or "")["width"]
        if width is not None and int(width) > MAX_WIDTH:
            raise InputError(f"expected a frame pattern width of at most {MAX_WIDTH} digits, got {width} in "
                             f"{quoted(pattern)}")
        fields += 1
    if fields == 0:
        raise InputError(f"expected a frame pattern that uses {{index}} (like {DEFAULT_PATTERN!r}), so that every "
                         f"frame gets its own file, got {quoted(pattern)}")
    if any(bad in literal for bad in ("/", "\\")):
        raise InputError(f"expected a frame pattern without folders (set output.dir for those), got "
                         f"{quoted(pattern)}")
    first = pattern.format(index=0)
    if first.startswith("."):
        raise InputError(f"expected a frame pattern not starting with '.' (hidden names are for temporary "
                         f"files), got {quoted(pattern)}")
    if not first.lower().endswith(suffixes):
        raise InputError(f"expected a frame pattern of {' or '.join(suffixes)} file names, got {quoted(pattern)}")
    last = pattern.format(index=max((MAX_FRAMES if count is None else count) - 1, 0))
    if len(os.fsencode(last)) > _NAME_MAX:
        raise InputError(f"expected a frame pattern giving names of at most {_NAME_MAX} bytes, got "
                         f"{len(os.fsencode(last))} bytes from {quoted(pattern)}")
    return pattern


def depth_pattern(pattern: str, depth_format: str) -> str:
    """Where a frame's depth map goes: ``depth/`` and the frame's name with the format's extension."""
    return f"depth/{os.path.splitext(pattern)[0]}.{depth_format}"
