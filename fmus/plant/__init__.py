"""The 7-DoF plant: symbolic model, generated code, FMU contract and Python twin."""

__all__ = []
