"""Running a scenario: the run, its output folder, and the command line.

runner (run, validate, recover), outputs (atomic files, JSON rules), cli (the ``slungload`` command).
"""

__all__: list[str] = []
