"""Gain parsing collects every problem; the float solves agree with numpy."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.base import GainError, parse_gains, solve2, solve3

SEEDS = range(8)


def test_gains_from_scalars_diagonals_and_matrices():
    g = parse_gains({"K_a": 2.0, "K_b": [1, 2, 3], "K_c": [[1, 2], [3, 4]]}, {"K_a": 2, "K_b": 3, "K_c": 2})
    assert g["K_a"].tolist() == [[2.0, 0.0], [0.0, 2.0]]
    assert np.diag(g["K_b"]).tolist() == [1.0, 2.0, 3.0]
    assert g["K_c"].tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_every_gain_problem_is_reported_at_once():
    with pytest.raises(GainError) as info:
        parse_gains({"K_a": [1, 2, 3], "K_x": 1, "K_o": [1, "a"]}, {"K_a": 2, "K_b": 2}, {"K_o": 2})
    problems = info.value.problems
    assert any("unknown gain 'K_x'" in p for p in problems)
    assert any("missing gain 'K_b'" in p for p in problems)
    assert any("K_a: expected 2 diagonal entries" in p for p in problems)
    assert any("K_o: not numeric" in p for p in problems)
    assert isinstance(info.value, ValueError)


def test_optional_gain_absent_or_none():
    assert "K_o" not in parse_gains({"K_a": 1, "K_o": None}, {"K_a": 1}, {"K_o": 1})


@pytest.mark.parametrize("solve, n", [(solve2, 2), (solve3, 3)])
@pytest.mark.parametrize("seed", SEEDS)
def test_solve_matches_numpy(solve, n, seed):
    rng = np.random.default_rng(seed)
    A, b = rng.normal(size=(n, n)), rng.normal(size=n)
    np.testing.assert_allclose(solve(A.ravel().tolist(), b.tolist()), np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


def test_singular_systems_raise():
    with pytest.raises(np.linalg.LinAlgError, match="singular 2x2"):
        solve2([1.0, 2.0, 2.0, 4.0], [1.0, 1.0])
    with pytest.raises(np.linalg.LinAlgError, match="singular 3x3"):
        solve3([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0])
