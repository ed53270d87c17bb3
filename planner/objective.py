"""What a plan is judged by: Γ = γ1·max T_i + γ2·Σ I_i (the seed's performance index) or the sum of costs Σ T_i."""

from __future__ import annotations

import enum

__all__ = ["Objective"]


class Objective(enum.StrEnum):
    """The objective a search compares plans by (hill climbing's orders, ``auto``'s candidates)."""

    GAMMA = "gamma"
    SOC = "soc"

    @classmethod
    def parse(cls, value: str) -> Objective:
        try:
            return cls(value)
        except ValueError:
            raise ValueError(f"objective must be one of {[o.value for o in cls]}, got {value!r}") from None
