"""Control laws for the suspended platform; they know nothing of FMUs."""

__all__ = []
