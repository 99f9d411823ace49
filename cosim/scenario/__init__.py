"""Scenarios: reading and validating scenario files, assembling a system from one, expectations.

load (reading), schema (the JSON schema), assemble (scenario -> system), expect (expectations),
registry (controllers by name), signals (the built-in signal blocks).
"""

__all__: list[str] = []
