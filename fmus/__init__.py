"""Physics models, generated code, FMI boilerplate and the FMU build."""

__all__ = []
