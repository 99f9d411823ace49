"""The scenario schema (cosim/scenario/schema.py): the engine's core keys, and the sections and words
an application adds through its default system."""

from __future__ import annotations

import pytest

from cosim import errors, plugins
from cosim.scenario.load import parse_scenario
from cosim.scenario.schema import OPEN_KEYS, SCENARIO_SCHEMA, _key_schema, scenario_schema

_TWO_KEYS = (
    "name: s\nsimulation: {duration: 1}\nsystem: {feedback: FEEDBACK}\n"
    "disturbances:\n  - {kind: KIND, port: a.u, profile: constant, value: 1}\n"
)


def _scenario(feedback: str, kind: str) -> str:
    return _TWO_KEYS.replace("FEEDBACK", feedback).replace("KIND", kind)


class _Vendor:
    """A default system with words of its own for both open keys."""

    SCENARIO_ENUMS = {"system.feedback": ["measured", "modelled"], "disturbances.kind": ["gust"]}


@pytest.mark.parametrize("key", sorted(OPEN_KEYS))
def test_the_engine_names_no_values_for_an_open_key(key):
    """The core schema takes any non-empty string there: the values are the application's."""
    schema = _key_schema(SCENARIO_SCHEMA, OPEN_KEYS[key])
    assert "enum" not in schema and schema["type"] == "string" and schema["minLength"] == 1


def test_without_an_application_any_word_passes_the_schema(monkeypatch):
    monkeypatch.setattr(plugins, "default_system", lambda: plugins.NoDefaultSystem())
    sc = parse_scenario(_scenario("anything", "whatever"), "s.yaml")
    assert sc.data["system"] == {"feedback": "anything"}
    with pytest.raises(errors.ScenarioError) as info:
        parse_scenario(_scenario("''", "whatever"), "s.yaml")
    assert info.value.problems[0].startswith("s.yaml:3: key 'system.feedback': ")


def test_without_an_application_a_feedback_is_refused_when_wired():
    """The engine alone wires nothing, so any feedback it is asked for is an error naming it."""
    with pytest.raises(errors.ScenarioError, match="feedback 'estimator' needs a default system"):
        plugins.NoDefaultSystem.wire_default(None, "estimator")
    plugins.NoDefaultSystem.wire_default(None)  # not given: nothing to refuse


def test_an_applications_words_are_the_values_checked_with_file_line_and_key(monkeypatch):
    monkeypatch.setattr(plugins, "default_system", lambda: _Vendor())
    parse_scenario(_scenario("modelled", "gust"), "s.yaml")
    with pytest.raises(errors.ScenarioError) as info:
        parse_scenario(_scenario("true_state", "wind"), "s.yaml")
    assert info.value.problems == [
        "s.yaml:3: key 'system.feedback': expected one of measured, modelled, got 'true_state'",
        "s.yaml:5: key 'disturbances[0].kind': expected one of gust, got 'wind'",
    ]


def test_the_applications_words_leave_the_core_schema_as_it_was(monkeypatch):
    """The enums go into a copy: the engine's :data:`SCENARIO_SCHEMA` names no values after."""
    monkeypatch.setattr(plugins, "default_system", lambda: _Vendor())
    schema = scenario_schema()
    assert _key_schema(schema, OPEN_KEYS["disturbances.kind"])["enum"] == ["gust"]
    assert all("enum" not in _key_schema(SCENARIO_SCHEMA, p) for p in OPEN_KEYS.values())


def test_words_for_an_unknown_key_or_of_the_wrong_type_are_every_one_refused(monkeypatch):
    class Wrong:
        SCENARIO_ENUMS = {"controller.name": ["lqr"], "system.feedback": "true_state", "disturbances.kind": []}

    monkeypatch.setattr(plugins, "default_system", lambda: Wrong())
    with pytest.raises(errors.CosimError) as info:
        scenario_schema()
    assert info.value.problems == [
        "SCENARIO_ENUMS 'controller.name': not a key whose values the application names "
        "(those are: system.feedback, disturbances.kind)",
        "SCENARIO_ENUMS 'system.feedback': its values must be a non-empty list of strings, got 'true_state'",
        "SCENARIO_ENUMS 'disturbances.kind': its values must be a non-empty list of strings, got []",
    ]
