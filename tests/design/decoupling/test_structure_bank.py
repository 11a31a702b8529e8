"""structure-bank (Ding 2008, Sec. 13.1.2; nullspace method): every feasible row realised, exactly
decoupled, with the least order, on seeded random plants; the aircraft plant in three realisations.

Accuracy rule: R_u, R_d and the 0-fault columns are measured by composing the exported generator with the
plant (:func:`fdi_cli.model.internal.relative_transfer`: ‖R(p)‖ relative to ‖|R_y(p)||G(p)|‖ at random
points, i.e. to the generator's and the plant's size) and must be ≤ 1e-9; the 1-faults ≥ the floor 1e-6.

Least order, computed independently of the design (SLICOT AB08ND on system pencils, no nullspace code):
the left Kronecker indices ν_i of P = [A − λI, E_0; C, F_0] (E_0 = [E_d, E_f of the 0-faults]) are the
row degrees of a minimal polynomial basis of its left nullspace, so D_k(P) = Σ_{ν_i ≤ k} (k − ν_i + 1) is
the dimension of the rows of degree ≤ k. Appending a fault column f_j gives the rows that annihilate
f_j; strong detection at s = 0 is tested with f_j entering through an integrator state (the rows whose
fault numerator vanishes at 0). The least degree of a row seeing f_j is the smallest k with
D_k(P_j) < D_k(P), and the least order of a structure row is the maximum over its 1-faults (a row of
degree k is realised with k states; a proper residual of McMillan degree k has a polynomial numerator
of degree ≤ k, for plants with (A, [B E_d]) controllable, as these random plants are).
"""

from __future__ import annotations

import numpy as np
import pytest
from aircraft import aircraft_plant
from conftest import random_plant

from fdi_cli.design.registry import get_method
from fdi_cli.errors import MethodNotApplicable
from fdi_cli.model.internal import relative_transfer
from fdi_cli.numerics.nullspace import check_points, decoupling_error

LIMIT, FLOOR = 1e-9, 1e-6


def _left_indices(A, B, C, D):
    from slycot import ab08nd

    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    out = ab08nd(n, m, p, A.copy(), B.copy(), C.copy(), D.copy(), equil="S", tol=1e-10)
    return [int(k) for k in out[7][:out[4]]]


def _dim(idx, k):
    return sum(k - nu + 1 for nu in idx if nu <= k)


def least_order(pl, zero, one, strong_dc):
    """(feasible, least order) by AB08ND on the pencils (module docstring)."""
    E = np.hstack([pl.Ed, pl.Ef[:, zero]])
    F = np.hstack([pl.Fd, pl.Ff[:, zero]])
    base = _left_indices(pl.A, E, pl.C, F)
    if not base:
        return False, None
    order = 0
    for j in one:
        e, f = pl.Ef[:, [j]], pl.Ff[:, [j]]
        if strong_dc:  # f_j through an integrator state ξ' = f: rows with φ(0) = 0
            n = pl.n
            Aa = np.block([[pl.A, e], [np.zeros((1, n + 1))]])
            idx = _left_indices(Aa, np.vstack([E, np.zeros((1, E.shape[1]))]), np.hstack([pl.C, f]), F)
        else:
            idx = _left_indices(pl.A, np.hstack([E, e]), pl.C, np.hstack([F, f]))
        ks = [k for k in range(pl.n + 2) if _dim(idx, k) < _dim(base, k)]
        if not ks:
            return False, None
        order = max(order, ks[0])
    return True, order


def _random_case(rng, case):
    """Every third plant is tall and thin (n ∈ [30, 40], m ∈ [3, 4], k_d = 1, at most m − 3 0-faults per row):
    residual spaces of dimension 2–3 over a basis of order ≈ n, i.e. least-order rows of degree 10–20 built
    from several basis rows (a one-row space is the whole basis, stabilised by injection); the others
    n ∈ [4, 40], m ∈ [3, 10]."""
    if case % 3 == 2:
        n, m, kd = int(rng.integers(30, 41)), int(rng.integers(3, 5)), 1
    else:
        n = int(rng.integers(4, 41))
        m = int(rng.integers(3, 11))
        kd = int(rng.integers(1, min(3, m - 1) + 1))
    kf = int(rng.integers(4, 9))
    pl = random_plant(rng, n=n, m=m, ku=2, kd=kd, kf=kf, fault_kinds=["process", "actuator", "sensor"])
    rows = []
    for _ in range(3):
        nz = int(rng.integers(0, (min(m - kd, kf - 1) if case % 3 != 2 else m - 3) + 1))
        zero = set(rng.choice(kf, size=nz, replace=False).tolist())
        rows.append([0 if j in zero else 1 for j in range(kf)])
    return pl, rows


def test_structure_bank_random_plants():
    rng = np.random.default_rng(1613)
    realised = least = unverified = total = 0
    worst = {}  # least order -> worst relative decoupling (u, d, 0-faults) of the exported rows
    for case in range(30):
        pl, rows = _random_case(rng, case)
        expect = [least_order(pl, [j for j, b in enumerate(r) if b == 0], [j for j, b in enumerate(r) if b == 1],
                              True) for r in rows]
        try:
            res = get_method("structure-bank").design(pl, {"structure": rows, "strong": "dc", "seed": 0})
        except MethodNotApplicable:
            assert not any(ok for ok, _ in expect), (case, expect)
            continue
        done = res.checks["realised_rows"]
        labels = ["".join(map(str, r)) for r in rows]
        feasible = {lab for lab, (ok, _) in zip(labels, expect) if ok}
        assert set(done) <= feasible, (case, done, expect)
        for lab in feasible - set(done):  # feasible but not verified to 1e-9: said so, and counted
            assert any(lab in w and "does not verify" in w for w in res.warnings), (case, lab, res.warnings)
            unverified += 1
        total += sum(ok for ok, _ in expect)
        gen = res.generator
        for gi, lab in enumerate(done):
            r = rows[labels.index(lab)]
            sysr = gen.system.rows([gi])
            zero = [j for j, b in enumerate(r) if b == 0]
            part = [s for s in res.checks["rows"] if s["structure"] == lab][0]
            assert part["least_order"] == expect[labels.index(lab)][1], (case, lab, part, expect)
            if part["least_order_reached"]:
                assert part["order"] == part["least_order"]
                least += 1
            else:  # the whole basis: exact, higher order, and said so
                assert part["order"] > part["least_order"] and any("whole basis" in w for w in res.warnings)
            rels = [relative_transfer(pl, sysr, "u"), relative_transfer(pl, sysr, "d")]
            assert max(rels) <= LIMIT, (case, lab, rels)
            pts = check_points(pl.A, sysr)
            for j, f in enumerate(pl.faults):
                if j in zero:
                    rel = decoupling_error(sysr, pl.A, pl.B, pl.C, pl.D, pl.Ef[:, [j]], pl.Ff[:, [j]], False, pl.ku, pts)
                    assert rel <= LIMIT, (case, lab, f.name, rel)
                    rels.append(rel)
                else:
                    assert relative_transfer(pl, sysr, "f", [f.column]) >= FLOOR, (case, lab, f.name)
            realised += 1
            worst[part["least_order"]] = max(worst.get(part["least_order"], 0.0), max(rels))
        assert gen.system.is_stable() and gen.order == sum(res.checks["orders"])
        assert gen.groups == tuple((i,) for i in range(len(done)))
        assert set(gen.signatures) == {f.name for f in pl.faults}
    print(f"feasible rows {total}, realised {realised} (least order {least}), not verified {unverified}")
    print("worst relative decoupling by least order:", {k: f"{v:.1e}" for k, v in sorted(worst.items())})
    assert sum(1 for k in worst if k >= 14) >= 3, worst  # high-degree rows occur, and met the limit above
    assert realised >= 30 and least == realised and unverified == 0, (realised, least, unverified)


def _pair_rows(pl):
    kf = len(pl.faults)
    return [[0 if j in (i, i + 1) else 1 for j in range(kf)] for i in range(0, kf, 2)]


@pytest.mark.parametrize("strong", ["none", "dc"])
def test_aircraft_three_realisations(strong):
    """Rows decoupling one pair of faulty actuators: the same rows in all three realisations (weakly).
    At DC the series and similar forms keep the airframe's bias integrator (an uncontrollable mode at
    s = 0 that the observer must reject, so its output direction is blocked at DC); the minimal form
    drops it, so strongly at DC it may realise more rows, never fewer."""
    done = {}
    for real in ("series", "similar", "minimal"):
        pl = aircraft_plant(real)
        res = get_method("structure-bank").design(pl, {"structure": _pair_rows(pl), "strong": strong})
        done[real] = set(res.checks["realised_rows"])
        assert res.generator.system.is_stable()
    assert done["series"] == done["similar"]
    if strong == "none":
        assert done["series"] == done["minimal"] and len(done["series"]) == 4
    else:
        assert done["series"] <= done["minimal"]


def test_infeasible_rows_are_named():
    pl = aircraft_plant("minimal")
    kf = len(pl.faults)
    rows = [[1] * kf, [0] * (kf - 1) + [1]]  # the second decouples 7 faults + 3 winds from 6 outputs
    res = get_method("structure-bank").design(pl, {"structure": rows, "strong": "none"})
    assert res.checks["realised_rows"] == ["1" * kf]
    assert any("rank [G_d G_0] = 6 = m" in w for w in res.warnings)
    with pytest.raises(MethodNotApplicable, match="no row"):
        get_method("structure-bank").design(pl, {"structure": rows[1:], "strong": "none"})


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_rows_maximise_the_smallest_fault_gain(seed):
    """#19 item 2: each row is the maximin combination of the rows of its least order. Recomputed from the
    export: gain of 1-fault j = |Q(0) [0; G_fj(0)]| / ‖[E_f; F_f]_j‖ (strong at DC) over the generator size
    (Σ_p ‖Q(p)‖²_F)^1/2 at the reported probe points; its minimum equals the reported one (1e-6 relative),
    is ≥ the unoptimised combination's (equal weights) and ≤ the dual bound (1e-9 relative)."""
    rng = np.random.default_rng(1900 + seed)
    pl = random_plant(rng, n=int(rng.integers(8, 16)), m=6, ku=2, kd=1, kf=4, fault_kinds=["process", "actuator"])
    res = get_method("structure-bank").design(pl, {"structure": [[1, 1, 1, 1], [1, 1, 0, 1]], "strong": "dc"})
    gen = res.generator
    checked = 0
    for gi, lab in enumerate(res.checks["realised_rows"]):
        part = [s for s in res.checks["rows"] if s["structure"] == lab][0]
        mm = part["maximin"]
        if "min_gain" not in mm:
            continue
        sysr = gen.system.rows([gi])
        probe = np.array([complex(*z) for z in mm["probe_points"]])
        size = float(np.sqrt(sum(np.linalg.norm(Q) ** 2 for Q in sysr.freqresp(probe))))
        Q0 = sysr.freqresp(np.array([0.0]))[0]
        gains = []
        for j, b in enumerate(lab):
            if b == "1":
                e, f = pl.Ef[:, [j]], pl.Ff[:, [j]]
                G0 = f - pl.C @ np.linalg.solve(pl.A, e)
                gains.append(abs((Q0[:, pl.ku:] @ G0).item()) / float(np.linalg.norm(np.vstack([e, f]))) / size)
        g = min(gains)
        assert abs(g - mm["min_gain"]) <= 1e-6 * mm["min_gain"], (lab, g, mm)
        assert g >= mm["unoptimised_min_gain"] * (1 - 1e-9) and g <= mm["dual_bound"] * (1 + 1e-9), (lab, g, mm)
        checked += 1
    assert checked >= 1
