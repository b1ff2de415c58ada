"""Authoring a path: :class:`EditSession` (the spec under edit, no browser needed) and the ``flythrough edit``
web editor on viser (:mod:`flythrough.edit.app`), which only calls the session."""

from flythrough.edit.session import EditSession

__all__ = ["EditSession"]
