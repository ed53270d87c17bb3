"""The methods' robot limits, in a module light enough for listing the methods (no numpy, scipy or numba)."""

from __future__ import annotations

__all__ = ["COORDINATION_MAX_ROBOTS"]

#: the coordination diagram is N-dimensional; beyond this its search is hopeless within any time limit
COORDINATION_MAX_ROBOTS = 10
