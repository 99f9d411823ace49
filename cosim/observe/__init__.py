"""What watches a run: the MCAP log, the KPIs and the taps that feed them.

mcaplog (the run's log), kpi (generic KPIs and their registry), taps (buffers the loop fills).
"""

__all__: list[str] = []
