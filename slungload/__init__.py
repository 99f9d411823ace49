"""slungload, the application on the :mod:`cosim` engine: our plant, its controllers and the paper.

The default system of our FMUs (:mod:`~slungload.defaults`), the control laws as blocks
(:mod:`~slungload.control`), the crane KPIs (:mod:`~slungload.kpis`), the operator's motion
(:mod:`~slungload.signals`), the 3-D scene (:mod:`~slungload.scene`), the plots of a run
(:mod:`~slungload.plots`), the linear analysis (:mod:`~slungload.analysis`) and the study report
(:mod:`~slungload.report`). The engine imports nothing of this package; it finds these built-ins
through the entry points pyproject.toml declares (:mod:`cosim.plugins`).
"""

__all__: list[str] = []
