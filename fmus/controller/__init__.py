"""Our three-time-scale controller (composite / superposition laws) as a Co-Simulation FMU."""
