"""A pair term declared in one place: an Option row with its ``PairTerm`` joins the force pass's pair loop.

The term registered here touches no file of wsph: its row (flag, tag, label, where it is on, the rate it adds to)
and its ``@wp.func`` are all there is. The force pass then applies it from both sides of each pair (half lists
turn the roles), and the rates it adds are the brute-force sum over every pair within the support.
"""

import dataclasses
from typing import Any

import numpy as np
import pytest
import warp as wp
from regression_cases import build_case

from wsph import terms
from wsph.solver import Solver

STIFFNESS = 1.0e5  # [m^2/(kg s^2)]: the test term's strength


@wp.func
def spring_term(params: Any, a: Any, b: Any, g: Any, d: Any):
    """A pairwise repulsion ``k m_b (H - r) r_ab/|r_ab|`` [m/s^2] within the support H (a test term)."""
    return STIFFNESS * b.m * (a.big_h - g.r) * g.rhat


def _rates(half: bool):
    """A periodic gas's rates from a pass over its recorded lists (with half lists each near pair once, its
    reaction the term with the roles turned)."""
    cfg, state = build_case("tensile-gas")
    solver = Solver(dataclasses.replace(cfg, half_list=half, sort_every=0), state)
    solver.evaluate()
    assert solver.list_mode == 2 and solver.key.half_list == half
    return solver, state.a.numpy()[: state.n_active].astype(np.float64)


def _spring_sum(solver) -> np.ndarray:
    """The test term summed over every pair within the support, by brute force in float64."""
    s = solver.state
    x, m = s.x.numpy()[: s.n].astype(np.float64), s.m.numpy()[: s.n].astype(np.float64)
    big_h = solver.config.support * float(s.h.numpy()[0])
    out = np.zeros((s.n_active, 3))
    for i in range(s.n_active):
        dx = x[i] - x
        dx[:, :2] -= np.round(dx[:, :2])  # the periodic unit square
        r = np.linalg.norm(dx, axis=1)
        near = (r > 0.0) & (r <= big_h)
        out[i] = ((STIFFNESS * m[near] * (big_h - r[near]))[:, None] * dx[near] / r[near, None]).sum(axis=0)
    return out


@pytest.mark.parametrize("half", [False, True])
def test_a_registered_pair_term_joins_the_force_pass(monkeypatch, half):
    _, without = _rates(half)
    monkeypatch.setattr(terms, "OPTIONS", terms.OPTIONS)  # the table as it was, after the test
    monkeypatch.setattr(terms, "_BY_FLAG", dict(terms._BY_FLAG))
    terms.register(terms.Option("test_spring", "tspring", "test spring", "registered by the test", lambda c: True,
                                pair=terms.PairTerm("a", spring_term)))
    solver, with_term = _rates(half)
    assert solver.key.test_spring and "tspring" in solver.key.suffix
    expected = _spring_sum(solver)
    scale = np.abs(expected).max()
    assert scale > 10.0 * np.abs(without).max()  # the term dominates the rates the difference is taken of
    np.testing.assert_allclose(with_term - without, expected, atol=1e-5 * scale)
    np.testing.assert_allclose((with_term - without).sum(axis=0), 0.0, atol=1e-4 * scale)  # pairwise: no net force


def test_register_refuses_a_flag_twice_or_an_unknown_rule(monkeypatch):
    monkeypatch.setattr(terms, "OPTIONS", terms.OPTIONS)
    monkeypatch.setattr(terms, "_BY_FLAG", dict(terms._BY_FLAG))
    with pytest.raises(ValueError, match="'laminar'"):
        terms.register(terms.Option("laminar", "x", "x", "x", lambda c: False))
    with pytest.raises(ValueError, match="unknown flag 'nope'"):
        terms.register(terms.Option("new_term", "new", "x", "x", lambda c: False, requires=("nope",)))
    with pytest.raises(ValueError, match="rate must be one of"):
        terms.PairTerm("dv", spring_term)
    with pytest.raises(ValueError, match="'dim' cannot be a flag"):  # key.dim is the key's own
        terms.register(terms.Option("dim", "d", "x", "x", lambda c: False))
    with pytest.raises(ValueError, match="must require 'continuity'"):  # drho is written with continuity only
        terms.register(terms.Option("new_term", "new", "x", "x", lambda c: False, pair=terms.PairTerm("drho",
                                                                                                        spring_term)))
