"""Procedural objects of the Ravens-style scenes (lengths in metres): see :mod:`.primitives`."""

from .primitives import *  # noqa: F403
