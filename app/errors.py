"""The errors the app layer adds to the planner's (:class:`planner.FleetplanError`)."""

from __future__ import annotations

from planner import FleetplanError

__all__ = ["NotFound"]


class NotFound(FleetplanError, KeyError):
    """An id or name that names nothing: a planning job, a saved scenario or a shipped map (the API's 404).

    ``args[0]`` is the id asked for; subclasses say what kind of thing was not found in ``__str__``.
    """

    what = "item"

    def __str__(self) -> str:
        return f"no {self.what} {self.asked}"

    @property
    def asked(self) -> str:
        """The id asked for, quoted, cut to 80 characters (ids come from URLs, which may be long)."""
        text = repr(str(self.args[0]) if self.args else "")
        return text if len(text) <= 80 else text[:76] + "...'"
