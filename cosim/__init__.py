"""Co-simulation orchestration: FMU blocks, master loop, scenarios, logging, command line."""

__all__ = []
