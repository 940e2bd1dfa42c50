"""The perception room's checkpoint error (kept apart so that `perception.provenance` and
`perception.training` can both raise it without importing each other)."""

from __future__ import annotations

from reasoning.errors import CurlbotError

__all__ = ["CheckpointError"]


class CheckpointError(CurlbotError, ValueError):
    """A checkpoint cannot be used: wrong format/version, or it does not match the data."""
