"""Normal ranks shared between the structural tests of one check (fdi_cli/analysis/normal_ranks.py)."""

from __future__ import annotations

import numpy as np
from conftest import random_plant

from fdi_cli.analysis import normal_ranks
from fdi_cli.analysis.check import check_plant
from fdi_cli.numerics.zeros import normal_rank


def _counting(monkeypatch):
    calls = []

    def counted(sys, **kw):
        calls.append(kw)
        return normal_rank(sys, **kw)

    monkeypatch.setattr(normal_ranks, "normal_rank", counted)
    normal_ranks._answer.cache_clear()  # no answer left from an earlier test
    return calls


def test_a_repeated_question_is_answered_once_with_the_same_numbers(monkeypatch):
    calls = _counting(monkeypatch)
    pl = random_plant(np.random.default_rng(3), n=5, m=3, ku=2, kd=1, kf=2)
    first = normal_ranks.shared_normal_rank(pl.A, pl.Ef, pl.C, pl.Ff, rtol=1e-9)
    again = normal_ranks.shared_normal_rank(pl.A.copy(), pl.Ef.copy(), pl.C.copy(), pl.Ff.copy(), rtol=1e-9)
    assert len(calls) == 1 and again is first
    assert first.to_dict() == normal_rank((pl.A, pl.Ef, pl.C, pl.Ff), rtol=1e-9).to_dict()


def test_other_data_tolerance_or_points_are_computed(monkeypatch):
    calls = _counting(monkeypatch)
    pl = random_plant(np.random.default_rng(4), n=5, m=3, ku=2, kd=1, kf=2)
    args = (pl.A, pl.Ef, pl.C, pl.Ff)
    normal_ranks.shared_normal_rank(*args, rtol=1e-9)
    normal_ranks.shared_normal_rank(*args, rtol=1e-8)
    normal_ranks.shared_normal_rank(*args, rtol=1e-9, seed=1)
    normal_ranks.shared_normal_rank(*args, rtol=1e-9, points=4)
    normal_ranks.shared_normal_rank(pl.A, pl.Ef[:, :1], pl.C, pl.Ff[:, :1], rtol=1e-9)
    E = pl.Ef.copy()
    E[0, 0] += 1e-15 * max(1.0, abs(E[0, 0]))  # one bit differs: a different question
    normal_ranks.shared_normal_rank(pl.A, E, pl.C, pl.Ff, rtol=1e-9)
    assert len(calls) == 6


def test_check_asks_each_single_additive_fault_once(monkeypatch):
    """Detectability and identifiability of a single additive fault ask the same G_fi, the isolability cross-check
    and the identifiability of all faults the same [G_f1 … G_fl]: each distinct question is computed once."""
    calls = _counting(monkeypatch)
    asked = []
    key = normal_ranks._key

    def recording(arrays, *args):
        asked.append(key(arrays, *args))
        return asked[-1]

    monkeypatch.setattr(normal_ranks, "_key", recording)
    pl = random_plant(np.random.default_rng(8), n=4, m=3, ku=2, kd=1, kf=3)
    res = check_plant(pl)
    singles = [key((pl.A, pl.Ef[:, [j]], pl.C, pl.Ff[:, [j]]), 1e-9, 5, 0) for j in range(3)]
    assert all(asked.count(k) == 2 for k in singles)
    assert asked.count(key((pl.A, pl.Ef, pl.C, pl.Ff), 1e-9, 5, 0)) == 2
    assert len(calls) == len(set(asked)) == len(asked) - 4
    assert res["detectability"]["f1"]["deciding"]["rank"] == res["detectability"]["f1"]["normal_rank"]
