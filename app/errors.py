"""The errors the app layer adds to the planner's (:class:`planner.FleetplanError`), and :func:`without_paths`,
which every message a client gets from the service goes through."""

from __future__ import annotations

import re

from planner import FleetplanError

__all__ = ["NotFound", "without_paths"]

# an absolute path (two or more parts) that is not part of a URL or a unit such as m/s
_ABSOLUTE_PATH = re.compile(r"(?<![\w.:/~-])/(?:[\w.@+-]+/)+([\w.@+-]+)")


def without_paths(text: str) -> str:
    """``text`` with every absolute file path cut to its last part (``/opt/x/static_maps/indoor.map`` →
    ``indoor.map``): a client must not learn the installation's folders from an error message (a compiled
    kernel's error names its source file)."""
    return _ABSOLUTE_PATH.sub(lambda m: m.group(1), text)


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
