"""What the panels tell the scene: the typed view options and the one-shot view actions.

:class:`~app.viz.panels.Panels` owns the widgets and hands a new frozen :class:`ViewOptions` to its
``on_options`` callback whenever one changes, and a :class:`ViewAction` to ``on_action`` for a button that
does something once (a camera preset, a snapshot, a recording). :class:`~app.viz.scene.SceneView` passes the
two callbacks in; neither module imports the other.
"""

from __future__ import annotations

import enum
import fnmatch
from collections.abc import Sequence
from dataclasses import dataclass, replace

__all__ = [
    "HANDLES_MAX_ROBOTS",
    "LABELS_MAX_ROBOTS",
    "ColourBy",
    "PathStyle",
    "RecordFormat",
    "ViewAction",
    "ViewOptions",
]

HANDLES_MAX_ROBOTS = 6  # goal gizmos by default only for a few robots
LABELS_MAX_ROBOTS = 12  # name labels on robots and goals for at most this many shown robots


class ColourBy(enum.StrEnum):
    """How a heightmap's ground is coloured."""

    HEIGHT = "height"
    SLOPE = "slope"


class PathStyle(enum.StrEnum):
    """How the robots' paths are drawn: ``full`` lines, ``thin`` pale lines (large fleets), or ``none``."""

    FULL = "full"
    THIN = "thin"
    NONE = "none"


class RecordFormat(enum.StrEnum):
    MP4 = "mp4"
    GIF = "gif"


class ViewAction(enum.Enum):
    """One-shot requests from a panel button, for the client that pressed it."""

    FIT = "fit to map"
    TOP_DOWN = "top-down 2D"
    SNAPSHOT = "PNG snapshot"
    RECORD = "record"


@dataclass(frozen=True)
class ViewOptions:
    """Everything about *how* the shared scene is shown (not *what*: that is the session's).

    ``selected`` is the robot picked in the panel or by a click (None: none); ``only_selected`` draws only its
    path; ``robot_filter`` is a comma-separated list of robot ids or shell patterns (``r1*, r42``) that limits
    the drawn paths, goals and labels of a large fleet (empty: all); ``follow`` keeps every camera on the
    selected robot.
    """

    handles: bool = True
    hidden: bool = True
    colour_by: ColourBy = ColourBy.HEIGHT
    pair: str | None = None
    diagram_3d: bool = True
    obstacle_mode: bool = False
    path_style: PathStyle = PathStyle.FULL
    robot_labels: bool = True
    selected: str | None = None
    only_selected: bool = False
    robot_filter: str = ""
    follow: bool = False

    @staticmethod
    def for_fleet(n_robots: int, **changes: object) -> ViewOptions:
        """The defaults for a scenario of ``n_robots``: gizmos and labels only for small fleets, thin paths for
        large ones."""
        return ViewOptions(
            handles=n_robots <= HANDLES_MAX_ROBOTS,
            path_style=PathStyle.FULL if n_robots <= 24 else PathStyle.THIN,
            robot_labels=n_robots <= LABELS_MAX_ROBOTS,
        ).replace(**changes)

    def replace(self, **changes: object) -> ViewOptions:
        return replace(self, **changes)  # type: ignore[arg-type]

    def shown(self, ids: Sequence[str]) -> list[bool]:
        """Which robots' paths (and goals, labels) are drawn."""
        if self.only_selected and self.selected is not None:
            return [i == self.selected for i in ids]
        pats = [p.strip() for p in self.robot_filter.split(",") if p.strip()]
        if not pats:
            return [True] * len(ids)
        return [any(fnmatch.fnmatchcase(i, p) for p in pats) or i == self.selected for i in ids]
