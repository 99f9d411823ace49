"""A vendor's crane stand-in: a slewing boom with a compliant tip, as a bond-graph tool exports it."""

__all__: list[str] = []
