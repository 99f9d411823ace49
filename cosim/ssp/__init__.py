"""SSP systems: reading SSP/SSD files, building a system from one, exporting a scenario as SSP 1.0.

read (the SSD/SSP file), system (a system from it), export (a scenario's FMU part as SSP).
"""

__all__: list[str] = []
