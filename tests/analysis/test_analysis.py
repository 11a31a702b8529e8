"""Structural analysis (issue 3): Ding 2008 Examples 4.1–4.3, 6.1–6.3, Sec. 13.1; planted random plants."""
import itertools
import json

import numpy as np
import pytest
from budget import SLOW as BUDGET

from fdi_cli.analysis import check_plant, format_check_table
from fdi_cli.analysis.channels import ScaledPlant
from fdi_cli.analysis.decoupling import parity_existence, puidp
from fdi_cli.analysis.signatures import fault_signatures
from fdi_cli.model.plant import Fault, plant_from_matrices
from fdi_cli.numerics.linalg import left_null_space, rank_info
from fdi_cli.numerics.statespace import SS

TANK_A = np.array([[-0.0085, 0, 0.0085], [0, -0.0195, 0.0084], [0.0085, 0.0084, -0.0169]])
TANK_B = np.array([[0.0065, 0], [0, 0.0065], [0, 0]])
TANK_AI = [np.diag([-0.0214, 0, 0]), np.diag([0, 0.0371, 0]), np.diag([0, 0, -0.0262]),
           np.array([[-0.0085, 0, 0.0085], [0, 0, 0], [0.0085, 0, -0.0085]]), np.diag([0, 0.0111, 0]),
           np.array([[0, 0, 0], [0, -0.0084, 0.0084], [0, 0.0084, -0.0084]])]


def plant(A, B, C, D=None, Ed=None, Fd=None, Ef=None, Ff=None, faults=None, mult=(), domain="continuous", ts=None):
    return plant_from_matrices(A, B, C, D, Ed, Fd, Ef, Ff, domain=domain, ts=ts, faults=faults, extra_faults=mult)


def three_tank(multiplicative=True, **kw):
    Ef = np.hstack([np.zeros((3, 3)), TANK_B])
    Ff = np.hstack([np.eye(3), np.zeros((3, 2))])
    faults = [Fault(name=f"f{i + 1}", kind="sensor" if i < 3 else "actuator", column=i) for i in range(5)]
    mult = [Fault(name=f"theta_A{i + 1}", kind="multiplicative", dA=Ai) for i, Ai in enumerate(TANK_AI)] if multiplicative else []
    return plant(TANK_A, TANK_B, np.eye(3), Ef=Ef, Ff=Ff, faults=faults, mult=mult, **kw)


EHSA_A = np.array([[-884.67, 0, -3.06e5, 0, 0], [0, -3.6244e4, 0, 12.19e-4, -26.28], [1, 0, 0, 0, 0],
                   [0, -3.29e10, 5.02e12, 0, 0], [0, 1, 0, 0, 0]])
EHSA_B = np.array([[3.3973e4], [0], [0], [0], [0]])
EHSA_C = np.array([[0, 0, 0, 1, 0], [0, 0, 0, 0, 1.0]])
EHSA_Ed = np.array([[0], [-1 / 7], [0], [0], [0]])


def ehsa():
    Ef = np.hstack([EHSA_B, np.zeros((5, 2))])
    Ff = np.hstack([np.zeros((2, 1)), np.eye(2)])
    faults = [Fault(name="f1", kind="actuator", column=0), Fault(name="f2", kind="sensor", column=1),
              Fault(name="f3", kind="sensor", column=2)]
    return plant(EHSA_A, EHSA_B, EHSA_C, Ed=EHSA_Ed, Ef=Ef, Ff=Ff, faults=faults)


LIP_A = np.array([[0, 0, -1.95, 0], [0, 0, 0, 1.0], [0, -0.12864, -1.9148, -0.0082], [0, 21.4745, 26.31, -0.1362]])
LIP_B = np.array([[0], [0], [-6.1343], [84.303]])
LIP_C = np.eye(4)[:3]


def lip100():
    Ef = np.hstack([LIP_B, np.zeros((4, 3))])
    Ff = np.hstack([np.zeros((3, 1)), np.eye(3)])
    faults = [Fault(name="f_A", kind="actuator", column=0)] + [Fault(name=f"f_S{i}", kind="sensor", column=i) for i in (1, 2, 3)]
    return plant(LIP_A, LIP_B, LIP_C, Ed=LIP_B, Ef=Ef, Ff=Ff, faults=faults)




@pytest.fixture(scope="module")
def tank_result():
    groups = [list(g) for g in itertools.combinations([f"theta_A{i}" for i in range(1, 7)], 3)]
    groups += [["f1", "f2", "f3"], ["f4", "f5"], ["theta_A1", "theta_A2"], ["theta_A3", "theta_A4"], ["theta_A5", "theta_A6"]]
    return check_plant(three_tank(), groups=groups)


def test_example_4_1_detectability_and_transfer(tank_result):
    assert tank_result["faults"] == ["f1", "f2", "f3", "f4", "f5"] + [f"theta_A{i}" for i in range(1, 7)]
    assert all(tank_result["detectable"].values())
    for i in range(1, 7):
        d = tank_result["detectability"][f"theta_A{i}"]
        assert d["needs_excitation"] and d["normal_rank"] == 1
    # exact f4 -> y1 transfer of the digest (corrected A): num/den at s = 0.01j
    s = 0.01j
    G = np.linalg.solve(s * np.eye(3) - TANK_A, TANK_B[:, [0]])[0, 0]
    ref = np.polyval([0.0065, 2.366e-4, 1.6834e-6], s) / np.polyval([1, 0.0449, 4.9614e-4, 7.9254e-7], s)
    assert abs(G - ref) < 2e-3 * abs(ref)


def test_example_4_2_isolability(tank_result):
    iso = tank_result["isolability"]
    assert tank_result["isolable"] is False and iso["claim_l_le_m"]["holds"] is False
    g = iso["groups"]
    assert g["f1,f2,f3"]["isolable"] and g["f4,f5"]["isolable"]
    for pair in ("theta_A1,theta_A2", "theta_A3,theta_A4", "theta_A5,theta_A6"):
        assert g[pair]["isolable"]
    names = tank_result["faults"]
    th = [names.index(f"theta_A{i}") for i in range(1, 7)]
    bad_pairs = [(a + 1, b + 1) for a in range(6) for b in range(a + 1, 6) if not iso["pairwise"][th[a]][th[b]]]
    assert bad_pairs == [(2, 5)]
    bad_triples = sorted(tuple(int(x[-1]) for x in k.split(",")) for k, v in g.items()
                         if k.count("theta") == 3 and not v["isolable"])
    assert bad_triples == [(1, 2, 5), (1, 3, 4), (2, 3, 5), (2, 3, 6), (2, 4, 5), (2, 5, 6), (3, 5, 6)]
    # Thm 4.3/4.4 only as labelled diagnostics
    assert "false as stated" in iso["markov_diagnostics"]["theorem_4_3_quantities"]["label"]


def test_corollary_4_3_on_the_system_matrix_of_the_plant():
    """Cor. 4.3 (additive faults): isolable iff rank [A − pI, E_f; C, F_f] = n + l; the rank is read on the
    plant's own system matrix (an independent SVD at a random point), not on the l·n-state block realisation."""
    from fdi_cli.analysis.isolability import isolability

    rng = np.random.default_rng(4)
    n, m = 4, 3
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    B, C = rng.standard_normal((n, 1)), rng.standard_normal((m, n))
    for l in (2, 3, 4):  # l ≤ m: isolable (generic E_f); l = 4 > m: not
        Ef = rng.standard_normal((n, l))
        res = isolability(plant(A, B, C, Ef=Ef, Ff=np.zeros((m, l))))
        p0 = 0.3 + 0.7j
        R = np.block([[A - p0 * np.eye(n), Ef], [C, np.zeros((m, l))]])
        want = int(np.linalg.matrix_rank(R))
        c43 = res["corollary_4_3"]
        assert c43["rosenbrock_rank"] == want and c43["n_plus_l"] == n + l
        assert c43["holds"] is (want == n + l) is (l <= m) is res["isolable"]


def test_example_4_3_identifiability(tank_result):
    idn = tank_result["identifiability"]
    assert idn["groups"]["f1,f2,f3"]["identifiable"] is True
    act = idn["groups"]["f4,f5"]
    assert act["identifiable"] is False and act["causal"] is False and act["rank_F"] == 0
    assert idn["single"]["theta_A1"] is False
    assert tank_result["identifiable"] is False


def test_example_6_1_lip100_puidp():
    r = puidp(lip100())
    assert r["rank_Gfd"] == 3 and r["rank_Gd"] == 1 and r["solvable"]
    assert r["per_fault"]["f_A"]["solvable"] is False  # E_d = B: the actuator fault looks like friction
    assert all(r["per_fault"][f"f_S{i}"]["solvable"] for i in (1, 2, 3))


def test_example_6_2_6_3_ehsa():
    P = ehsa()
    r = puidp(P)
    assert (r["rosenbrock_fd"], r["rosenbrock_d"]) == (7, 6) and r["solvable"]
    par = parity_existence(P)
    assert (par["sigma_min"], par["sigma_max"]) == (2, 3)
    assert par["min_order"] == 3
    assert [(o["s"], o["rank_fod"], o["rank_od"]) for o in par["orders"]] == [(2, 6, 6), (3, 8, 7)]
    v = par["verification"]
    assert v["ok"] and v["decoupling_residual"] < 1e-6 and v["scaled_decoupling_residual"] < 1e-10


def test_ehsa_full_check_json():
    res = check_plant(ehsa())
    json.dumps(res)
    assert res["decoupling"]["puidp"]["solvable"]
    assert res["signatures"]["weak"] == ["111"]
    assert res["decoupling"]["uio"]["condition_I"]["holds"] is False  # C E_d = 0
    assert "deciding_fd" in res["decoupling"]["puidp"]
    table = format_check_table(res)
    assert "achievable signatures: 1 (0 also strong" in table  # the EHSA residual has a zero at DC
    assert "  f1 f2 f3\n   1  1  1   weak only" in table


def test_an_undetectable_fault_is_named_as_why_equal_ranks_are_not_isolable():
    """rank [G_f1 G_f2] = Σ rank G_fi = 1 with G_f1 ≡ 0: Thm 4.2's rank equality holds, isolability does not (a fault
    the outputs never see cannot be told apart); the table must say why, not print equal ranks next to 'no'."""
    P = plant(-np.eye(1), np.ones((1, 1)), np.ones((1, 1)), Ef=np.zeros((1, 2)), Ff=np.array([[0.0, 1.0]]),
              faults=[Fault(name="leak", kind="process", column=0), Fault(name="sensor", kind="sensor", column=1)])
    res = check_plant(P)
    assert res["isolable"] is False and res["detectable"] == {"leak": False, "sensor": True}
    assert res["isolability"]["rank_all"] == res["isolability"]["sum_of_ranks"] == 1
    table = format_check_table(res)
    assert "isolable iff equal and every G_fi ≠ 0" in table
    assert "  not detectable, so not isolable: leak (G_fi ≡ 0)" in table


def test_example_13_1_fault_subset_scheme():
    """5 generic faults, 3 outputs: 10 residuals each decoupled from 2 faults (Table 13.1)."""
    rng = np.random.default_rng(13)
    A = rng.standard_normal((4, 4)) - 3 * np.eye(4)
    P = plant(A, rng.standard_normal((4, 1)), rng.standard_normal((3, 4)), Ef=rng.standard_normal((4, 5)))
    sig = fault_signatures(ScaledPlant(P))
    weight3 = sorted(s for s in sig.weak if s.count("1") == 3)
    assert len(weight3) == 10 and weight3 == sorted(set(weight3))
    assert all(s.count("1") >= 3 for s in sig.weak)  # cannot decouple 3 of 5 faults with m = 3
    assert "11111" in sig.weak
    # single-fault isolation with the first five residuals of Table 13.1
    table = ["11100", "11010", "10110", "01110", "11001"]
    cols = ["".join(t[i] for t in table) for i in range(5)]
    assert len(set(cols)) == 5 and all(table_s in sig.weak for table_s in table)


def test_multiplicative_excitation_directions():
    A = -np.eye(2)
    B = np.eye(2)
    dB = np.array([[1.0, 0.0], [0.0, 0.0]])  # θ acts on the first input only
    P = plant(A, B, np.eye(2), mult=[Fault(name="thB", kind="multiplicative", dB=dB)])
    res = check_plant(P)
    d = res["detectability"]["thB"]
    assert d["detectable"] and d["needs_excitation"]
    ne = np.array(d["non_exciting_constant_inputs"])
    assert ne.shape == (1, 2) and abs(abs(ne[0, 1]) - 1) < 1e-12
    assert res["identifiable"] is False


# ------------------------------------------------------------------------------------------------
# edge cases: never crash
def test_edge_cases():
    rng = np.random.default_rng(4)
    A = np.diag([-1.0, -2.0, 3.0])  # unstable, state 3 unobservable
    C = np.array([[1.0, 1.0, 0.0]])  # m = 1
    Ef = np.column_stack([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 0], [0, 0, 1.0]])
    P = plant(A, rng.standard_normal((3, 1)), C, Ef=Ef)
    res = check_plant(P)
    json.dumps(res)
    assert res["detectable"] == {"f1": True, "f2": True, "f3": False, "f4": False}
    assert res["isolable"] is False
    assert res["plant"]["observable"] is False and res["plant"]["stable"] is False
    assert any("identical channels" in w for w in res["warnings"])
    assert res["isolability"]["pairwise"][0][1] is False
    assert res["signatures"]["weak"] == ["1100"]  # m = 1: no decoupling of one fault from the other
    format_check_table(res)
    # m = k_d: no residual decoupled from d, UIO warning
    P2 = plant(-np.eye(2), np.ones((2, 1)), np.array([[1.0, 0.5]]), Ed=np.array([[1.0], [0.0]]), Ef=np.eye(2))
    r2 = check_plant(P2)
    assert r2["signatures"] == {"weak": [], "strong": []}
    assert any("m = k_d" in w for w in r2["warnings"])
    assert r2["decoupling"]["puidp"]["solvable"] is False
    # no faults
    r3 = check_plant(plant(-np.eye(2), np.ones((2, 1)), np.eye(2)))
    assert r3["faults"] == [] and r3["signatures"]["weak"] == []
    # discrete plant
    r4 = check_plant(plant(0.5 * np.eye(2), np.ones((2, 1)), np.eye(2), Ef=np.eye(2), domain="discrete", ts=0.1))
    assert r4["signatures"]["strong"] == ["01", "10", "11"]


# ------------------------------------------------------------------------------------------------
# planted random structure: >= 200 cases over n = 2..30
def _planted(seed):
    rng = np.random.default_rng(seed)
    n = 2 + seed % 29
    m = int(rng.integers(2, 6))
    kd = int(rng.integers(1, m))
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    A -= (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(n)
    B = rng.standard_normal((n, 1))
    C = rng.standard_normal((m, n))
    Ed = rng.standard_normal((n, kd))
    Fd = rng.standard_normal((m, kd)) if rng.random() < 0.5 else np.zeros((m, kd))
    c = rng.standard_normal((kd, 1))
    # a generic fault column; with F_d = 0 and k_d >= n it needs feedthrough to leave span(G_d)
    e_rand, f_rand = rng.standard_normal((n, 1)), rng.standard_normal((m, 1)) * (rng.random() < 0.5 or kd >= n)
    Ef = np.hstack([e_rand, Ed @ c, np.zeros((n, 1)), e_rand])
    Ff = np.hstack([f_rand, Fd @ c, np.zeros((m, 1)), f_rand])
    return plant(A, B, C, Ed=Ed, Fd=Fd, Ef=Ef, Ff=Ff), (A, C, Ed, Fd, Ef, Ff)


def _direct_check(A, C, Ed, Fd, Ef, Ff, seed):
    """Independent verification on the unscaled transfer matrices at one random point."""
    rng = np.random.default_rng(seed + 999)
    p = complex(rng.uniform(0.3, 2), rng.uniform(0.3, 2))
    Gd = SS(A, Ed, C, Fd).freqresp([p])[0]
    Gf = SS(A, Ef, C, Ff).freqresp([p])[0]
    N = left_null_space(Gd)  # residual directions decoupled from d at p
    assert np.abs(N @ Gd).max() < 1e-9 * max(np.abs(Gd).max(), 1.0)
    g = [np.linalg.norm(N @ Gf[:, [j]]) / max(np.linalg.norm(Gf[:, j]), 1e-300) for j in range(4)]
    return g, rank_info(np.hstack([Gd, Gf[:, [1]]]), 1e-9), rank_info(Gd, 1e-9)


@pytest.mark.parametrize("block", range(5))
def test_planted_random_plants(block):
    for seed in range(block * 42, block * 42 + 42):  # 210 cases
        P, (A, C, Ed, Fd, Ef, Ff) = _planted(seed)
        r = puidp(P)
        pf = r["per_fault"]
        assert pf["f1"]["solvable"] and pf["f4"]["solvable"], seed  # generic column: decoupling exists
        assert not pf["f2"]["solvable"] and not pf["f3"]["solvable"], seed  # in span of E_d / zero
        sig = fault_signatures(ScaledPlant(P))
        assert sig.free_signature == "1001", (seed, sig.free_signature)
        assert all(s[1] == "0" and s[2] == "0" and s[0] == s[3] for s in sig.weak), seed
        g, r_df, r_d = _direct_check(A, C, Ed, Fd, Ef, Ff, seed)
        assert g[0] > 1e-6 and g[3] > 1e-6, (seed, g)  # "exists" confirmed by a null-space computation
        assert r_df.rank == r_d.rank, seed  # "does not exist" confirmed by the rank deficiency
        if P.n <= 8:
            par = parity_existence(P)
            assert par["solvable"] and par["verification"]["ok"], seed


@pytest.mark.slow
def test_planted_full_check_budgeted():
    """check_plant end to end on planted plants (FDI_SLOW_BUDGET scales the count)."""
    count = max(1, int(12 * BUDGET))
    for seed in range(1000, 1000 + count):
        P, _ = _planted(seed)
        res = check_plant(P)
        json.dumps(res)
        assert res["detectable"] == {"f1": True, "f2": True, "f3": False, "f4": True}
        assert res["isolability"]["pairwise"][0][3] is False
        assert res["detectable_decoupled"] == {"f1": True, "f2": False, "f3": False, "f4": True}


def test_decoupling_that_removes_a_fault_is_said_so_in_check_and_design():
    """A process fault entering like the disturbance: detectable, but every residual decoupled from d is blind to
    it; `fdi check` and a decoupling parity design say so, naming the fault; a fault that survives is not named."""
    from conftest import random_plant

    from fdi_cli.design.registry import get_method
    from fdi_cli.model.options import validate_options

    rng = np.random.default_rng(7)
    p = random_plant(rng, 3, 3, 1, kd=1, kf=2, domain="discrete", fault_kinds=["sensor", "process"])
    Ef = p.Ef.copy()
    Ef[:, 1] = p.Ed[:, 0]
    from dataclasses import replace

    p = replace(p, Ef=Ef)
    res = check_plant(p)
    assert res["detectable"]["f2"] and not res["detectable_decoupled"]["f2"] and res["detectable_decoupled"]["f1"]
    msg = [w for w in res["warnings"] if w.startswith("decoupling d removes")]
    assert len(msg) == 1 and "f2" in msg[0] and "f1" not in msg[0]
    meth = get_method("ui-parity")
    d = meth.design(p, validate_options(meth.options, {}, "design.options", None))
    msg = [w for w in d.warnings if "decoupling d removes" in w]
    assert len(msg) == 1 and "f2" in msg[0] and "f1" not in msg[0]
