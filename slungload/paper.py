"""The paper's studies: the ``paper:`` section of a study scenario, the manifest of studies, their checks.

A study scenario says what it reproduces in its ``paper:`` section (the figure or table, the
paper's claim and numbers, which of our quantities to show beside them, our finding); the
manifest (``paper_studies.yaml`` beside this module) lists the figures and tables in the paper's
order and every study the report expects. The section is validated with the scenario
(:data:`PAPER_SCHEMA` is declared as ``SCENARIO_SECTIONS`` by :mod:`slungload.defaults`);
:func:`paper_problems` adds the checks a JSON schema cannot make (every ``{name}`` of the prose
is a quantity of ``show``, with no format spec; every ``format`` formats a number; every
``paper.kpis`` value is a number), so that a study the report cannot render is refused before
anything runs.
"""

from __future__ import annotations

import string
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cosim import errors
from cosim.scenario.load import Scenario, key_lines, validate_document
from cosim.scenario.schema import object_schema

__all__ = [
    "PAPER_SCHEMA",
    "QUANTITY_SCHEMA",
    "MANIFEST",
    "Figure",
    "Manifest",
    "load_manifest",
    "paper_problems",
    "format_problem",
    "LINEAR",
    "MEASURES",
    "STATS",
]

#: Attributes of the study's law linearized at rest on its plant (:class:`~slungload.analysis.closed_loop.RestLoop`).
LINEAR = ("max_real", "frequency", "fastest", "max_z", "min_stable_gain")
#: Quantities of a run computed by the report (:mod:`slungload.report`).
MEASURES = ("initial_command", "clamped_fraction", "energy_first_second")
#: Statistics of a recorded signal: :func:`cosim.scenario.expect.statistic`'s, and ``share_true``
#: (share of samples above 0.5).
STATS = ("abs_max", "max", "min", "range", "final", "abs_final", "mean", "rms", "share_true")
#: The manifest of the paper's studies.
MANIFEST = Path(__file__).with_name("paper_studies.yaml")

_NAME = {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_]*$"}
_TEXT = {"type": "string", "minLength": 1}


_SOURCES = ("kpi", "signal", "linear", "measure", "param")
#: One quantity of ours: where it comes from (exactly one of ``kpi``, ``signal``, ``linear``,
#: ``measure``, ``param``), of which study, relative to which study, and how it is printed.
QUANTITY_SCHEMA = object_schema(
    {
        "kpi": {"type": "string", "minLength": 1, "description": "a dotted key of kpis.json"},
        "signal": {"type": "string", "pattern": r"^[^.\s]+\.\S+$", "description": "a logged 'block.port'"},
        "stat": {"enum": list(STATS), "description": "of the signal (default abs_max)"},
        "after": {"type": "number"},
        "before": {"type": "number"},
        "linear": {"enum": list(LINEAR)},
        "measure": {"enum": list(MEASURES)},
        "param": {"type": "string", "minLength": 1, "description": "a scenario parameter 'block.name'"},
        "study": {"type": "string", "minLength": 1, "description": "another study (scenario name); default this one"},
        "relative_to": {
            "type": "string",
            "minLength": 1,
            "description": "another study: the value is ours / theirs - 1",
        },
        "format": {"type": "string", "description": "a Python format spec (default .3g)"},
    },
    oneOf=[{"required": [k]} for k in _SOURCES],
)

PAPER_SCHEMA: dict[str, Any] = object_schema(
    {
        "figure": {**_TEXT, "description": "the paper's figure or table the study belongs to (groups the report)"},
        "source": {**_TEXT, "description": "where in the paper"},
        "row": {**_TEXT, "description": "the study's label in its figure's table"},
        "case": {**_TEXT, "description": "the paper's case (S1, S2: Table I) when the figure has several"},
        "claim": {**_TEXT, "description": "what the paper reports, in a sentence"},
        "kpis": {"type": "object", "description": "the published KPIs, keyed like kpis.json"},
        "values": {
            "type": "object",
            "propertyNames": _NAME,
            "additionalProperties": {"type": "number"},
            "description": "the paper's numbers for quantities of show, by name",
        },
        "show": {
            "type": "object",
            "propertyNames": _NAME,
            "additionalProperties": QUANTITY_SCHEMA,
            "description": "our quantities the finding names, {name} in its text",
        },
        "finding": {**_TEXT, "description": "what we find, with {name} for each quantity of show"},
        "note": {"type": "string"},
    },
    ("figure", "source"),
    description="what the study reproduces: the paper's figure, claim and numbers, our quantities and finding",
)

_COLUMN = {
    **QUANTITY_SCHEMA,
    "properties": {
        **QUANTITY_SCHEMA["properties"],
        "label": _TEXT,
        "show": {**_NAME, "description": "a quantity of each study's show, by name"},
        "paper_format": {"type": "string", "description": "the paper's number (default format)"},
    },
    "required": ["label"],
    "oneOf": [{"required": [k]} for k in (*_SOURCES, "show")],
}

_MANIFEST_SCHEMA = object_schema(
    {
        "figures": {
            "type": "array",
            "minItems": 1,
            "items": object_schema(
                {
                    "figure": _TEXT,
                    "title": _TEXT,
                    "claim": _TEXT,
                    "columns": {"type": "array", "items": _COLUMN},
                    "analyses": {"type": "array", "items": {"type": "string", "minLength": 1}},
                    "notes": {"type": "array", "items": _TEXT},
                },
                ("figure", "title"),
            ),
        },
        "studies": {"type": "array", "minItems": 1, "items": {"type": "string", "minLength": 1}, "uniqueItems": True},
    },
    ("figures", "studies"),
)


@dataclass(frozen=True)
class Figure:
    """One figure or table of the paper as the report renders it."""

    figure: str
    title: str
    claim: str | None
    columns: tuple[dict[str, Any], ...]
    analyses: tuple[str, ...]
    notes: tuple[str, ...]


@dataclass(frozen=True)
class Manifest:
    """The paper's figures in its order, and every study the report expects (scenario names)."""

    figures: tuple[Figure, ...]
    studies: tuple[str, ...]
    path: Path


def load_manifest(path: str | Path = MANIFEST, analyses: tuple[str, ...] | None = None) -> Manifest:
    """Read and check the manifest of the paper's studies.

    ``analyses`` are the names a figure's ``analyses:`` may take (unchecked when ``None``).

    Raises
    ------
    ScenarioError
        The file is not valid YAML or not a manifest; every problem, with its line and key.

    Examples
    --------
    >>> m = load_manifest()
    >>> m.figures[0].figure, "table2_s2_ca" in m.studies
    ('Table II', True)
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise errors.ScenarioError(f"{path}: cannot read the manifest of the paper's studies: {exc}") from exc
    try:
        data = yaml.safe_load(text)
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise errors.ScenarioError(f"{path}: not valid YAML: {exc}") from exc
    lines, dups = key_lines(node, str(path))  # the scenario loader's key -> line map
    problems = dups + validate_document(data, lines, str(path), _MANIFEST_SCHEMA)
    if not problems:
        names = {f["figure"] for f in data["figures"]}
        for i, f in enumerate(data["figures"]):
            problems += [
                f"{path}:{lines.get(('figures', i, 'analyses', j), 1)}: key 'figures[{i}].analyses[{j}]': "
                f"unknown analysis '{a}' (expected one of: {', '.join(analyses)})"
                for j, a in enumerate(f.get("analyses") or [])
                if analyses is not None and a not in analyses
            ]
        for i, f in enumerate(data["figures"]):
            for j, col in enumerate(f.get("columns") or []):
                for key in ("format", "paper_format"):
                    bad = format_problem(col.get(key))
                    if bad:
                        problems.append(
                            f"{path}:{lines.get(('figures', i, 'columns', j, key), 1)}: key "
                            f"'figures[{i}].columns[{j}].{key}': {bad}"
                        )
        if len(names) != len(data["figures"]):
            problems.append(f"{path}: key 'figures': a figure is listed twice")
    if problems:
        raise errors.ScenarioError(f"{path}: invalid manifest of the paper's studies", problems)
    figures = tuple(
        Figure(
            f["figure"],
            f["title"],
            f.get("claim"),
            tuple(f.get("columns") or ()),
            tuple(f.get("analyses") or ()),
            tuple(f.get("notes") or ()),
        )
        for f in data["figures"]
    )
    return Manifest(figures, tuple(data["studies"]), path)


def format_problem(spec: Any) -> str | None:
    """Why ``spec`` cannot format the report's numbers (``None``: it can, or it is not given).

    Examples
    --------
    >>> format_problem(".1%") is None
    True
    >>> print(format_problem("zz"))  # doctest: +ELLIPSIS
    'zz' is not a format spec for a number (e.g. '.3g', '.1f', '+.1%'): Unknown format code 'z' ...
    """
    if spec is None:
        return None
    try:
        format(1.5, spec)
    except (ValueError, TypeError) as exc:
        return f"{spec!r} is not a format spec for a number (e.g. '.3g', '.1f', '+.1%'): {exc}"
    return None


def _non_numbers(value: Any, path: tuple[str, ...]) -> list[tuple[tuple[str, ...], Any]]:
    """The leaves of ``value`` (nested mappings) that are not numbers, with their key paths."""
    if isinstance(value, dict):
        return [bad for k, v in value.items() for bad in _non_numbers(v, path + (str(k),))]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return []
    return [(path, value)]


def paper_problems(scenario: Scenario) -> list[str]:
    """What the schema cannot check in ``scenario``'s ``paper:`` section, each with file, line and key.

    Every ``{name}`` in ``claim`` and ``finding`` must be a quantity of ``show`` given without a
    format spec or conversion (the quantity's ``format`` says how it is printed), every key of
    ``values`` a quantity of ``show``, every ``format`` a format spec for a number
    (:func:`format_problem`) and every value of ``kpis`` (nested by key) a number.

    Examples
    --------
    >>> from cosim.scenario.load import parse_scenario
    >>> sc = parse_scenario("name: s\\nsimulation: {duration: 1}\\npaper:\\n  figure: Fig 9\\n  source: V.E\\n"
    ...                     "  finding: 'ours {peak}'\\n", "s.yaml")
    >>> paper_problems(sc)
    ["s.yaml:6: key 'paper.finding': '{peak}' is not a quantity of paper.show (it has none)"]
    """
    paper = scenario.data.get("paper")
    if not isinstance(paper, dict):
        return []
    show = paper.get("show") or {}
    have = f"it has: {', '.join(sorted(show))}" if show else "it has none"
    problems = []
    for key in ("claim", "finding"):
        text = paper.get(key)
        if not isinstance(text, str):
            continue
        try:
            fields = [f for _, f, _, _ in string.Formatter().parse(text) if f is not None]
        except ValueError as exc:
            problems.append(f"{scenario.where('paper', key)}: not a valid text with {{name}} fields: {exc}")
            continue
        problems += [
            f"{scenario.where('paper', key)}: '{{{f}}}' is not a quantity of paper.show ({have})"
            for f in fields
            if f not in show
        ]
        problems += [
            f"{scenario.where('paper', key)}: "
            f"'{{{f}{'!' + conv if conv else ''}{':' + spec if spec else ''}}}': no format spec or "
            f"conversion in the text; write '{{{f}}}' and give the format as paper.show.{f}.format"
            for _, f, spec, conv in string.Formatter().parse(text)
            if f is not None and (spec or conv)
        ]
    problems += [
        f"{scenario.where('paper', 'values', k)}: not a quantity of paper.show ({have})"
        for k in (paper.get("values") or {})
        if k not in show
    ]
    problems += [
        f"{scenario.where('paper', 'show', n, 'format')}: {bad}"
        for n, q in show.items()
        if isinstance(q, dict) and (bad := format_problem(q.get("format")))
    ]
    problems += [
        f"{scenario.where('paper', 'kpis', *k)}: expected a number (the paper's value), got {v!r}"
        for k, v in _non_numbers(paper.get("kpis") or {}, ())
    ]
    return problems
