"""fleetplan's REST API (FastAPI): ``create_app(settings)`` builds it; ``fleetplan serve`` runs it with uvicorn.

Routes, formats and error codes follow the REST section of ../shared/interfaces.md (see docs/api.md).
"""

from .main import create_app

__all__ = ["create_app"]
