"""fleetplan's viser 3D visualiser: terrain, paths, collision regions, animated robots, interactive replanning.

``start_scene(service, settings)`` starts the scene beside a started :class:`~app.service.PlanningService`
(``fleetplan serve`` does this in the REST app's lifespan); ``python -m app.viz --scenario crossing`` runs it
stand-alone. Pure geometry lives in :mod:`app.viz.geometry`, :mod:`app.viz.timeline` and
:mod:`app.viz.diagram` (testable without a browser); :mod:`app.viz.session` holds the shared state that every
browser client sees; :mod:`app.viz.scene` draws it.
"""

from .library import Entry, ScenarioLibrary
from .scene import SceneHandle, SceneView, start_scene
from .session import Frame, Notice, SceneState, Session

__all__ = [
    "Entry",
    "Frame",
    "Notice",
    "ScenarioLibrary",
    "SceneHandle",
    "SceneState",
    "SceneView",
    "Session",
    "start_scene",
]
