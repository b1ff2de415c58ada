"""How a spec problem is worded: field paths, "did you mean", and pydantic's errors turned into one line each.

Every section model reports through these helpers, so a problem reads the same whichever section found it:
``path.position.keys[3]: what was expected``. A validator that finds several problems (or one below its own
field) packs them into one ``ValueError`` with :func:`problem_at` and :func:`raise_problems`;
:func:`validation_messages` unpacks them again, one message per problem.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from pydantic import BaseModel, ValidationError

from flythrough.errors import closest, quoted

#: Marks where one message carries several problems, or a field path below the validator's own.
_SEPARATOR = "\x1e"
_AT = "\x1f"


def unknown_name(what: str, value: str, known: Sequence[str]) -> str:
    """``unknown curve kind 'catmul-rom' (did you mean 'catmull-rom'?); expected one of: ...``."""
    hint = closest(value, known)
    suggestion = f" (did you mean {hint!r}?)" if hint else ""
    return f"unknown {what} {quoted(value)}{suggestion}; expected one of: {', '.join(known)}"


def problem_at(field: str, message: str) -> str:
    """A problem found by a model validator, ``field`` relative to the model (``keys[3]``)."""
    return f"{_AT}{field}{_AT}{message}"


def split_problem(problem: str) -> tuple[str, str]:
    """The field and message of a :func:`problem_at` problem (to place it under another field)."""
    field, message = problem[1:].split(_AT, 1)
    return field, message


def raise_problems(problems: list[str]) -> None:
    """Raise all problems of one validator at once (pydantic takes one error per validator)."""
    if problems:
        raise ValueError(_SEPARATOR.join(problems))


def dotted(loc: Sequence[str | int]) -> str:
    """A field path as written in the spec: ``path.position.keys[3]`` (long names cut)."""
    text = ""
    for part in loc:
        part = part if isinstance(part, int) or len(str(part)) <= 100 else quoted(str(part), 100)
        text += f"[{part}]" if isinstance(part, int) else f".{part}" if text else str(part)
    return text


def validation_messages(error: ValidationError, root: type[BaseModel]) -> list[str]:
    """One message per problem: ``field.path[3]: what was expected``, unknown fields with a suggestion.
    ``root`` is the model validated (its fields are the suggestions for an unknown top-level field)."""
    problems = []
    for item in error.errors(include_url=False):
        loc = [part for part in item["loc"] if not _is_union_tag(part)]
        if item["type"] == "extra_forbidden":
            known = _fields_at(root, loc[:-1])
            hint = closest(str(loc[-1]), known)
            suggestion = f"did you mean {hint!r}? " if hint else ""
            problems.append(f"{dotted(loc)}: unknown field ({suggestion}expected one of: {', '.join(known)})")
            continue
        message = "missing (a required field)" if item["type"] == "missing" else item["msg"]
        message = message.removeprefix("Value error, ")
        message = re.sub(r"^Input should be (?=greater|less)", "expected a number ", message)
        message = message.replace("Input should be ", "expected ")
        for part in message.split(_SEPARATOR):
            where = loc
            if part.startswith(_AT):
                relative, part = split_problem(part)
                where = [*loc, *_split_path(relative)]
            if item["type"] not in ("value_error", "missing") and "input" in item:
                part = f"{part}, got {quoted(item['input'])}{_literal_hint(item)}"
            problems.append(f"{dotted(where)}: {part}" if where else part)
    return problems


def _literal_hint(item: dict) -> str:
    """" (did you mean 'error'?)" for a near miss of a fixed set of words."""
    if item["type"] != "literal_error" or not isinstance(item.get("input"), str):
        return ""
    hint = closest(item["input"], re.findall(r"'([^']*)'", str(item["ctx"]["expected"])))
    return f" (did you mean {hint!r}?)" if hint else ""


def _is_union_tag(part: object) -> bool:
    """pydantic adds the member type (``str``, ``list[...]``) to the path of a union's errors."""
    return isinstance(part, str) and (part in ("str", "float", "int") or "[" in part or "function-" in part)


def _split_path(relative: str) -> list[str | int]:
    return [int(p) if p.isdigit() else p for p in re.findall(r"[^.\[\]]+", relative)]


def _fields_at(root: type[BaseModel], loc: list[str | int]) -> list[str]:
    """Field names of the model at a field path below ``root`` (for "did you mean")."""
    model = root
    for part in loc:
        field = model.model_fields.get(str(part))
        members = getattr(field.annotation, "__args__", (field.annotation,)) if field else ()
        nested = [t for t in members if _is_model(t)]
        if not nested:
            break
        model = nested[0]
    return [name for name in model.model_fields if name != "source"]


def _is_model(value: object) -> bool:
    return isinstance(value, type) and issubclass(value, BaseModel)
