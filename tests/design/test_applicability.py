"""Applicability is exact for the structural conditions (the registry's ``applicability``): on seeded random plants
(2–8 states, 1–4 outputs, 1–4 faults of every kind, 0–2 disturbances, 0–2 inputs, with and without feedthrough,
continuous and discrete), every method listed applicable with its default options either designs, or ends in a
NumericsError, or in a refusal that is not structural; every method listed not applicable gives its reason.

The rule that tells a structural refusal (MethodNotApplicable) from one that is not, by the class of its message:
structural are a comparison of dimensions (``k_f = 4 > m = 3``), a rank of the plant's matrices or transfer
matrices (``rank F_f``, ``rank G_yf``, ``rank [ρF_d, F_f]``, ``F_f F_fᵀ is singular``, feedthroughs that rule out a
finite norm), the time domain, a spec
section or option to declare (``declare``, ``needs option``, ``required``), no faults / disturbances / outputs, a
fault that acts on y directly where the algorithm needs F_f = 0, fault channels that are not isolated, sensors that
may or may not fail, and the finite (transmission) zeros of the plant's fault channel (A, E_f, C, F_f). Not
structural is everything the design computes on its way: a Riccati or LMI solution, chosen eigenvalues or poles, a
zero that meets a chosen eigenvalue, the verification of the result.

Budget (tests/budget.py): scaled(16) plants; the LMI-based methods (hinf-fi, fid-optimal and the expensive ones)
are designed on plants of at most LMI_STATES states only (their structural checks come first either way).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from budget import scaled
from conftest import random_plant

from fdi_cli.design.registry import all_methods, applicability
from fdi_cli.errors import MethodNotApplicable, NumericsError
from fdi_cli.model.options import validate_options

STRUCTURAL = re.compile(
    r"\b(k_f|k_d|k_u|m|n)\s*=\s*\d+\s*[<>≠]"  # a comparison of dimensions
    r"|[<>≠]\s*(k_f|k_d|k_u|m|n)\s*=\s*\d+"
    r"|\brank\s*(F_f|F_d|G_yf|G_yd|E_d|E_f|\[\s*ρ?F)"  # ranks of the plant's matrices and transfer matrices
    r"|F_f F_fᵀ is singular|with these feedthroughs"
    r"|\bdeclare|needs option|\brequired\b|missing required key"  # a spec section or option
    r"|continuous[- ]time only|discrete[- ]time only|needs plant\.ts"  # the time domain
    r"|\bno (additive )?faults\b|\bno unknown inputs?\b|\bno outputs\b|\bno disturbances?\b"
    r"|act on y directly|fault channels are not isolated|every output may fail|every output is declared fault-free"
    r"|finite zeros of \(A, E_f, C, F_f\)|transmission zeros .* of \(A, E_f, C, F_f\)")  # the plant's fault zeros
LMI = {"hinf-fi", "fid-optimal"}
LMI_STATES = 3


def _plant(seed: int):
    rng = np.random.default_rng(1000 + seed)
    n, m, kf = int(rng.integers(2, 9)), int(rng.integers(1, 5)), int(rng.integers(1, 5))
    kd, ku = int(rng.integers(0, 3)), int(rng.integers(0, 3))
    kinds = [k for k in ("sensor", "actuator", "process") if rng.random() < 0.7 and (ku or k != "actuator")]
    domain = "discrete" if seed % 2 else "continuous"
    plant = random_plant(rng, n, m, ku=ku, kd=kd, kf=kf, domain=domain, feedthrough=bool(rng.random() < 0.3),
                         fault_kinds=kinds or ["process"])
    return plant, f"seed {seed}: n={n} m={m} k_f={kf} k_d={kd} k_u={ku} {domain} {kinds}"


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(scaled(16, minimum=4)))
def test_every_applicable_method_designs_or_fails_for_a_non_structural_reason(seed):
    plant, desc = _plant(seed)
    structural = []
    for m in all_methods():
        why = applicability(m, plant)
        if why is not None:
            assert isinstance(why, str) and why.strip(), (desc, m.name)
            continue
        if (m.name in LMI or m.cost == "expensive") and plant.n > LMI_STATES:
            continue
        try:
            with np.errstate(all="ignore"):
                m.design(plant, validate_options(m.options, {}, "design", None, {}))
        except MethodNotApplicable as exc:
            if STRUCTURAL.search(exc.condition):
                structural.append(f"{m.name}: {exc.condition}")
        except NumericsError:
            pass
    assert not structural, f"{desc}: listed applicable, then refused for a structural reason: {structural}"


@pytest.mark.parametrize("text, structural", [
    ("k_f = 4 > m = 3: at most m faults can be isolated perfectly", True),
    ("rank F_f = 1 < k_f = 3: G_yf has zeros at infinity", True),
    ("no measurement-noise covariance: declare plant noise (R_v) or give option R", True),
    ("regularised unified Riccati: the solution does not verify (relative residual 7.9e-01 > 1e-08)", False),
    ("Alg. 6.5 step 4 fails: rank[α_1; …; α_n] < n (σ_min/σ_max = 8.0e-18)", False),
    ("q = -39.8 is an eigenvalue of A: (qI − A) is singular", False),
])
def test_the_rule_that_tells_structural_refusals(text, structural):
    assert bool(STRUCTURAL.search(text)) is structural


def test_fdi_methods_spec_lists_applicability_with_reasons(write_spec):
    import json

    from click.testing import CliRunner
    from conftest import plant_spec_dict

    from fdi_cli.cli import main

    plant = random_plant(np.random.default_rng(5), 3, 2, ku=1, kd=1, kf=3, fault_kinds=["sensor", "process"])
    path = write_spec(plant_spec_dict(plant, "three_faults", None))
    res = CliRunner().invoke(main, ["methods", path, "--json"])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads(res.output)["methods"]}
    assert len(rows) == len(all_methods())
    for r in rows.values():
        assert r["applies"] is (r["reason"] is None), r
    for name in ("isolation-freq", "isolation-parity"):  # k_f = 3 > m = 2 with the default faults (all three)
        assert not rows[name]["applies"] and "k_f = 3 > m = 2" in rows[name]["reason"]
    assert rows["fdf"]["applies"] and "needs option G" in rows["do-gefang"]["reason"]
    text = CliRunner().invoke(main, ["methods", path])
    assert text.exit_code == 0 and "isolation-freq" in text.output and "k_f = 3 > m = 2" in text.output
