"""Benchmark data in specs/benchmarks/*.yaml against the book's printed numbers.

The numbers are from S.X. Ding, *Model-based Fault Diagnosis Techniques* (Springer 2008), Sec. 3.7 and
the examples cited at each test, and from the "reference_checks" of the drafts in
../shared/reference/benchmark-drafts/. Printed values are typed in here as literals, each with its equation
or example. The specs are read with plain ``yaml.safe_load`` + numpy, so these tests do not depend on the
fdi loader. Only the ``load_spec`` tests at the end use it.

Tolerances: "one unit in the last printed digit" is used where the book prints rounded values. The book
truncates some entries (e.g. 0.6434 for 0.64348 in (3.58)), so half a unit is too strict. Otherwise the
tolerance is stated at the assertion.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
import yaml

SPECS = Path(__file__).resolve().parents[2] / "specs" / "benchmarks"
BENCHMARKS = ["dc_motor", "inverted_pendulum", "three_tank", "vehicle_lateral", "ehsa"]


# ---- helpers ------------------------------------------------------------------------------------

def load(name: str) -> dict:
    return yaml.safe_load((SPECS / f"{name}.yaml").read_text(encoding="utf-8"))


def mat(x) -> np.ndarray:
    """The format's matrix rule: nested lists are row-major, a flat list is ONE column, a number is 1x1."""
    if not isinstance(x, list):
        return np.array([[float(x)]])
    if all(not isinstance(v, list) for v in x):
        return np.array([[float(v)] for v in x])
    return np.array([[float(v) for v in row] for row in x])


def zoh(A, B, ts):
    """Exact ZOH by the block-exponential trick: expm([[A, B], [0, 0]] ts) = [[Ad, Bd], [0, I]]."""
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = A, B
    E = sl.expm(M * ts)
    return E[:n, :n], E[:n, n:]


def last_digit_unit(s: str) -> float:
    """One unit in the last printed digit of a number written as text ("0.0001125" -> 1e-7, "8.174e-06" -> 1e-9).
    Integers ("0", "1") are exact structural values in the printed matrices: tolerance 1e-12."""
    s = s.strip().lower()
    mant, _, exp = s.partition("e")
    if "." not in mant:
        return 1e-12
    decimals = len(mant.split(".")[1])
    return 10.0 ** (-decimals) * 10.0 ** (int(exp) if exp else 0)


def assert_printed(computed, printed, what):
    """Every entry of ``computed`` agrees with the printed text within one unit of its last digit."""
    computed = np.atleast_2d(np.asarray(computed, dtype=float))
    printed = [[p] if isinstance(p, str) else p for p in printed]
    assert computed.shape == (len(printed), len(printed[0])), f"{what}: shape {computed.shape}"
    for i, row in enumerate(printed):
        for j, s in enumerate(row):
            tol = last_digit_unit(s) * (1 + 1e-9) + 1e-12
            assert abs(computed[i, j] - float(s)) <= tol, \
                f"{what}[{i}][{j}] = {computed[i, j]:.8g}, printed {s} (tolerance {tol:.1e})"


def match_eigs(got, want, rtol, atol=0.0):
    """Each printed eigenvalue has a computed one within rtol*|want| + atol (a greedy one-to-one match)."""
    got = list(np.asarray(got, dtype=complex))
    for w in want:
        d = [abs(g - w) for g in got]
        k = int(np.argmin(d))
        assert d[k] <= rtol * abs(w) + atol, f"eigenvalue {w} not found (closest {got[k]:.6g})"
        got.pop(k)


def plant_mats(spec):
    p = spec["plant"]
    A, B, C = mat(p["A"]), mat(p["B"]), mat(p["C"])
    D = mat(p["D"]) if "D" in p else np.zeros((C.shape[0], B.shape[1]))
    return A, B, C, D


def freq_resp(A, B, C, D, s):
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


# ---- generic structure of every benchmark spec -------------------------------------------------------

TS = {"three_tank": 0.2, "inverted_pendulum": 0.03, "vehicle_lateral": 0.1, "dc_motor": (0.005, 0.01),
      "ehsa": (1e-4, 2e-4)}  # the sampling times asked for (the book's 0.03 / 0.1 for the discrete models)


@pytest.mark.parametrize("name", BENCHMARKS)
def test_spec_structure(name):
    s = load(name)
    assert s["fdi"] == 1
    assert s["name"] == name, "name must equal the file stem"
    # every benchmark is a CI regression gate: it states a FAR and at least one detection requirement
    req = s["requirements"]
    assert "far" in req and ("fdr" in req or "max_delay" in req)
    p = s["plant"]
    assert p["domain"] == "continuous"
    ts = float(p["ts"])
    want = TS[name]
    assert ts in want if isinstance(want, tuple) else ts == want
    A, B, C, D = plant_mats(s)
    n, k, m = A.shape[0], B.shape[1], C.shape[0]
    assert A.shape == (n, n) and B.shape == (n, k) and C.shape == (m, n) and D.shape == (m, k)
    assert (len(p["states"]), len(p["inputs"]), len(p["outputs"])) == (n, k, m)
    for d in s.get("disturbances", []):
        kd = mat(d["B"]).shape[1]
        assert mat(d["B"]).shape == (n, kd) and mat(d["D"]).shape == (m, kd)
        assert len(d["bound"]) == 1 and set(d["bound"]) <= {"l2", "peak"}, "exactly one bound (needed to simulate d)"
    names = [f["name"] for f in s["faults"]]
    assert len(set(names)) == len(names)
    for f in s["faults"]:
        if f["kind"] == "actuator":
            assert f["input"] in p["inputs"]
        elif f["kind"] == "sensor":
            assert f["output"] in p["outputs"]
        elif f["kind"] == "multiplicative":
            lo, hi = (float(x) for x in f["range"])
            assert lo <= hi
            for key, shape in (("A", (n, n)), ("B", (n, k)), ("C", (m, n)), ("D", (m, k))):
                if key in f:
                    assert mat(f[key]).shape == shape
    sim = s["simulation"]
    duration = float(sim["duration"])
    assert duration / ts <= 10001, "keep one spec's Monte Carlo small (<= ~10000 samples)"
    assert int(sim["runs"]) == 200 and int(sim["seed"]) == 1
    for sc in sim["scenarios"]:
        assert sc["fault"] in names
        assert 0 <= float(sc["start"]) < duration
    unc = s.get("uncertainty")
    if unc is not None:
        assert len(unc) == 1 and set(unc) <= {"norm_bounded", "polytopic", "stochastic", "parametric"}
    assert s["report"]["formats"] == ["html", "md", "json"]


# ---- three-tank DTS200 (Sec. 3.7.3) ----------------------------------------------------------------

def test_three_tank_characteristic_polynomial_and_eigenvalues():
    A, B, C, D = plant_mats(load("three_tank"))
    # Example 4.1 (seed lines 1784-1792): the fault transfer functions have the denominator
    # s^3 + 0.0449 s^2 + 0.0005 s (rounded to 4 decimals). This also shows that A22 = -0.0195: the printed
    # -0.00195 would give trace -0.02695.
    poly = np.poly(A)
    assert np.allclose(np.round(poly, 4), [1.0, 0.0449, 0.0005, 0.0], atol=1e-12), poly
    # exact coefficients of the corrected A (ch01-04 digest, Sec. 2B): 1, 0.0449, 4.9614e-4, 7.9254e-7
    assert np.allclose(poly, [1.0, 0.0449, 4.9614e-4, 7.9254e-7], rtol=0, atol=1e-9)
    # eig(A), draft reference_checks (derived): -0.0019152, -0.0145564, -0.0284284
    assert np.allclose(np.sort(np.linalg.eigvals(A).real), [-0.0284284, -0.0145564, -0.0019152], atol=1e-7)


def _torricelli():
    # Table 3.3: A_t = 154 cm^2, s13 = s23 = s0 = 0.5 cm^2, a1 = 0.46, a2 = 0.60, a3 = 0.45; g = 981 cm/s^2
    # (assumed, not in the table); printed operating point h = (45, 15, 30) cm.
    At, s13, s23, s0, a1, a2, a3, g = 154.0, 0.5, 0.5, 0.5, 0.46, 0.60, 0.45, 981.0
    h1, h2, h3 = 45.0, 15.0, 30.0
    k13 = a1 * s13 * np.sqrt(2 * g) / (2 * np.sqrt(h1 - h3)) / At   # dQ13/d(h1-h3) / A_t
    k32 = a3 * s23 * np.sqrt(2 * g) / (2 * np.sqrt(h3 - h2)) / At   # dQ32/d(h3-h2) / A_t
    k20 = a2 * s0 * np.sqrt(2 * g) / (2 * np.sqrt(h2)) / At         # dQ20/dh2 / A_t
    leak = [np.sqrt(2 * g) / (2 * np.sqrt(h)) / At for h in (h1, h2, h3)]  # d(theta sqrt(2 g h))/dh / A_t per theta
    return At, k13, k32, k20, leak


def test_three_tank_linearisation_reproduces_printed_model():
    s = load("three_tank")
    A, B, C, D = plant_mats(s)
    At, k13, k32, k20, leak = _torricelli()
    A_lin = np.array([[-k13, 0, k13], [0, -(k20 + k32), k32], [k13, k32, -(k13 + k32)]])
    # (3.66) prints 4 decimals: the spec's A (with A22 corrected) is the rounded linearisation.
    assert_printed(A_lin, [["-0.0085", "0", "0.0085"], ["0", "-0.0195", "0.0084"], ["0.0085", "0.0084", "-0.0169"]],
                   "Torricelli linearisation vs (3.66) corrected")
    assert np.array_equal(A, np.array([[-0.0085, 0, 0.0085], [0, -0.0195, 0.0084], [0.0085, 0.0084, -0.0169]]))
    assert np.allclose(B, [[0.0065, 0], [0, 0.0065], [0, 0]], atol=0) and abs(1 / At - 0.0065) < 1e-4
    assert np.array_equal(C, np.eye(3))


def test_three_tank_component_fault_matrices():
    s = load("three_tank")
    At, k13, k32, k20, leak = _torricelli()
    # (3.68) A_i. Leaks add an outflow theta sqrt(2 g h_i), so dA_ii = -leak_i. A pluggings scales a flow by
    # (1 + theta), so A_i is that flow's part of A. The signs of A2, A5 are corrected (the book prints +).
    want = {
        "theta_A1": np.diag([-leak[0], 0, 0]),
        "theta_A2": np.diag([0, -leak[1], 0]),
        "theta_A3": np.diag([0, 0, -leak[2]]),
        "theta_A4": np.array([[-k13, 0, k13], [0, 0, 0], [k13, 0, -k13]]),
        "theta_A5": np.diag([0, -k20, 0]),
        "theta_A6": np.array([[0, 0, 0], [0, -k32, k32], [0, k32, -k32]]),
    }
    faults = {f["name"]: f for f in s["faults"]}
    for name, W in want.items():
        f = faults[name]
        assert f["kind"] == "multiplicative"
        assert np.allclose(mat(f["A"]), W, atol=1e-4, rtol=0), name   # printed to 4 decimals
    # printed magnitudes (3.68): 0.0214, 0.0371, 0.0262, 0.0085, 0.0111, 0.0084
    assert_printed([[leak[0], leak[1], leak[2], k13, k20, k32]],
                   [["0.0214", "0.0371", "0.0262", "0.0085", "0.0111", "0.0084"]], "A_i magnitudes")
    assert [faults[n]["range"] for n in ("theta_A4", "theta_A5", "theta_A6")] == [[-1.0, 0.0]] * 3  # printed
    # additive faults (3.68): E_f = [0 B], F_f = [I3 0]
    assert [(f["kind"], f.get("output", f.get("input"))) for f in s["faults"][:5]] == [
        ("sensor", "h1_meas"), ("sensor", "h2_meas"), ("sensor", "h3_meas"), ("actuator", "Q1"), ("actuator", "Q2")]


def test_three_tank_uncertainty():
    """The physical reading of (3.67): the three linearised flow coefficients k13, k32, k20 scaled by (1 + θ),
    θ from sqrt(15/62) − 1 (the largest level difference, H_max = 62 cm) to the book's 1.362; every corner plant
    is compartmental (symmetric negative definite A) and so stable, unlike 29 % of the norm-bounded reading."""
    s = load("three_tank")
    A = plant_mats(s)[0]
    pars = {p["name"]: p for p in s["uncertainty"]["parametric"]["parameters"]}
    faults = {f["name"]: mat(f["A"]) for f in s["faults"] if "A" in f}
    for name, fault in (("k13", "theta_A4"), ("k32", "theta_A6"), ("k20", "theta_A5")):
        assert np.array_equal(mat(pars[name]["A"]), faults[fault])   # the k_j part of A
        assert float(pars[name]["upper"]) == 1.362                   # (3.67)
        assert float(pars[name]["lower"]) == pytest.approx(np.sqrt(15 / 62) - 1, abs=5e-4)
    Ms = [mat(pars[n]["A"]) for n in ("k13", "k32", "k20")]
    assert np.allclose(sum(Ms), A)  # A is the sum of its three coefficient parts
    for corner in itertools.product(*[(float(pars[n]["lower"]), float(pars[n]["upper"])) for n in pars]):
        Ac = A + sum(t * M for t, M in zip(corner, Ms))
        assert np.allclose(Ac, Ac.T) and np.max(np.linalg.eigvalsh(Ac)) < 0, corner


def _book_kalman_gain(Ad, C, Q, R):
    """The gain of Example 10.1: L = Y C'(C Y C' + R)^-1 with Y = lim P(k|k) (eq. 7.70; ch10-11 digest)."""
    X = sl.solve_discrete_are(Ad.T, C.T, Q, R)
    Y = X - X @ C.T @ np.linalg.solve(C @ X @ C.T + R, C @ X)
    return Y @ C.T @ np.linalg.inv(C @ Y @ C.T + R)


def test_three_tank_noise_reproduces_example_10_1_kalman_gains():
    s = load("three_tank")
    A = plant_mats(s)[0]
    ts = float(s["plant"]["ts"])
    Bw, Qw = mat(s["noise"]["process"]["B"]), mat(s["noise"]["process"]["covariance"])
    Rv = mat(s["noise"]["measurement"]["covariance"])
    Ad, Ew = zoh(A, Bw, ts)
    # The spec's noise, held over one sample, is Example 10.1's discrete model E_eta = I3, Sigma_eta = 0.1 I3.
    assert np.allclose(Ew, np.eye(3), atol=2e-3)
    assert np.allclose(Qw, 0.1 * np.eye(3)) and np.allclose(Rv, 0.1 * np.eye(3))
    Q = Ew @ Qw @ Ew.T
    # Example 10.1, printed gains (seed lines 11249-11285). The book's sampling time is not printed; at our
    # ts the gains agree to 1.5e-3. (T = 1 s reproduces the 3-sensor gain exactly; see the ch10-11 digest.)
    L3 = _book_kalman_gain(Ad, np.eye(3), Q, Rv)
    assert np.allclose(L3, [[0.3813, 0.0, 0.0007], [0.0, 0.3804, 0.0007], [0.0007, 0.0007, 0.3806]], atol=1.5e-3)
    L1 = _book_kalman_gain(Ad, np.array([[1.0, 0, 0]]), Q, Rv[:1, :1])
    assert np.allclose(L1.ravel(), [0.3816, 0.0452, 0.1107], atol=1.5e-3)


# ---- inverted pendulum LIP100 (Sec. 3.7.2) ---------------------------------------------------------

LIP_L = np.array([[6.9983, -0.0025, -1.9544], [-0.2552, 13.7523, -13.2474], [-0.4027, 0.0192, 11.9981],
                  [3.5602, 64.3490, -158.1113], [0.4596, -0.2586, -7.7164]])   # (3.62)-(3.63), printed
LIP_K = np.array([[-2.1000, 2.2151, 3.8604, 0.4819]])                          # printed
LIP_V = -2.1                                                                    # printed


def test_lip100_model_and_eigenvalues():
    s = load("inverted_pendulum")
    A, B, C, D = plant_mats(s)
    # (3.57) as printed; C = [I3 0] corrected (printed with a missing column)
    assert_printed(A, [["0", "0", "-1.95", "0"], ["0", "0", "0", "1.0"], ["0", "-0.12864", "-1.9148", "-0.0082"],
                       ["0", "21.4745", "26.31", "-0.1362"]], "A (3.57)")
    assert_printed(B, [["0"], ["0"], ["-6.1343"], ["84.303"]], "B (3.57)")
    assert np.array_equal(C, np.hstack([np.eye(3), np.zeros((3, 1))]))
    # draft reference_checks (derived): eig(A) = 0, 4.492563, -4.790053, -1.75351 (open loop unstable)
    assert np.allclose(np.sort(np.linalg.eigvals(A).real), [-4.790053, -1.75351, 0.0, 4.492563], atol=1e-5)
    # E_d = B (3.57); dE uses the same H as dB (3.59)
    assert np.array_equal(mat(s["disturbances"][0]["B"]), B)
    _lip100_linearisation_polytope(s, A, B)
    assert float(s["disturbances"][0]["bound"]["peak"]) == 0.0096           # Example 9.3


def _lip100_linearisation_polytope(s, A, B):
    """The uncertainty of the linearisation over |Φ| ≤ 10° (Sec. 3.7.2): vertex 1 is (3.57), vertex 2 (3.57) plus
    the difference of the Jacobians of (3.55)-(3.56) at Φ = 10° and 0, recomputed here from Table 3.2 by central
    differences (relative 1e-3 of each matrix)."""
    p = s["plant"]["nonlinear"]["parameters"]
    T = np.diag([p["n11"], p["n22"], p["n33"], p["n44"]])

    def f(x, u):
        _, phi, rd, pd = np.linalg.solve(T, x)
        F, den = p["K_r"] * u, p["N01_sq"] + p["N"] ** 2 * np.sin(phi) ** 2
        N, M, Th, g = p["N"], p["M"], p["Theta"], p["g"]
        rdd = (-N ** 2 * g * np.sin(phi) * np.cos(phi) - Th * p["F_r"] * rd + N * p["C"] * pd * np.cos(phi)
               + Th * N * pd ** 2 * np.sin(phi) + Th * F) / den
        pdd = (M * N * g * np.sin(phi) - M * p["C"] * pd + N * p["F_r"] * rd * np.cos(phi)
               - N ** 2 * pd ** 2 * np.sin(phi) * np.cos(phi) - N * F * np.cos(phi)) / den
        return T @ np.array([rd, pd, rdd, pdd])

    def jac(phi, h=1e-6):
        x0 = T @ np.array([0.0, phi, 0.0, 0.0])
        return (np.column_stack([(f(x0 + h * e, 0.0) - f(x0 - h * e, 0.0)) / (2 * h) for e in np.eye(4)]),
                (f(x0, h) - f(x0, -h)) / (2 * h))

    (J0, b0), (J1, b1) = jac(0.0), jac(np.deg2rad(10.0))
    v0, v1 = s["uncertainty"]["polytopic"]["vertices"]
    assert np.array_equal(mat(v0["A"]), A) and set(v0) == {"A"}
    assert np.allclose(mat(v1["A"]), A + J1 - J0, rtol=0, atol=1e-3 * np.abs(A).max())
    assert np.allclose(mat(v1["B"]).ravel(), B.ravel() + b1 - b0, rtol=0, atol=1e-3 * np.abs(B).max())
    assert np.array_equal(mat(v1["Ed"]), mat(v1["B"]))  # E_d = B


def test_lip100_zoh_reproduces_discrete_model_3_58():
    s = load("inverted_pendulum")
    A, B, C, D = plant_mats(s)
    Ad, Bd = zoh(A, B, float(s["plant"]["ts"]))
    # (3.58), T = 0.03 s, printed ("8.174e -0.06" in the source is 8.174e-06)
    assert_printed(Ad, [["1", "0.0001125", "-0.05685", "8.174e-06"],
                        ["0", "1.01", "0.01162", "0.03003"],
                        ["0", "-0.00384", "0.9441", "-0.0002962"],
                        ["0", "0.6434", "0.768", "1.005"]], "A_d (3.58)")
    assert_printed(Bd, [["0.005288"], ["0.03723"], ["-0.1792"], ["2.461"]], "B_d (3.58)")
    # A[3][4] = -0.0082 (printed) is what (3.58) was computed from: Table 3.2 physics (+8.16e-4) would give
    # A_d[3][4] = -3.3e-05 instead of the printed -2.962e-04.
    A_phys = A.copy()
    A_phys[2, 3] = 8.16e-4
    assert abs(zoh(A_phys, B, 0.03)[0][2, 3] - (-2.962e-4)) > 1e-4


def book_gain(s):
    """The printed LCF gain: option L of the spec's fdf design (single `design` or in `designs`)."""
    designs = s.get("designs") or [s["design"]]
    return next(d["options"]["L"] for d in designs if d.get("method") == "fdf")


def test_lip100_lcf_gain():
    s = load("inverted_pendulum")
    A, B, C, D = plant_mats(s)
    L = mat(book_gain(s))
    assert np.array_equal(L, LIP_L[:4])                      # the LCF gain of Sec. 3.7.2 = L1 of (3.62)
    # printed A - LC (seed lines 1166-1179). It agrees to rounding, except for 2 entries that are off by 2e-3
    # (-42.8745 vs -42.8760, -13.9129 vs -13.9131).
    printed = np.array([[-6.9983, 0.0025, 0.0044, 0], [0.2552, -13.7523, 13.2474, 1.0],
                        [0.4027, -0.1478, -13.9131, -0.0082], [-3.5602, -42.8760, 184.4213, -0.1362]])
    assert np.abs(A - L @ C - printed).max() < 2e-3
    # The book says the poles are -6, -6.5, -7, -7.5. They are not; but A - LC is stable (derived values).
    e = np.sort(np.linalg.eigvals(A - L @ C).real)
    assert np.allclose(e, [-13.815, -7.817, -6.999, -6.169], atol=1e-3)


def _lip_closed_loop(A, B, C, ctl):
    """Plant + controller with positive feedback u = Cc xc + Dc y + Dw w, xc' = Ac xc + Bc y + Bw w."""
    Ac, Bc, Cc, Dc = (mat(ctl[k]) for k in ("A", "B", "C", "D"))
    Bw, Dw = mat(ctl["Bw"]), mat(ctl["Dw"])
    Acl = np.block([[A + B @ Dc @ C, B @ Cc], [Bc @ C, Ac]])
    Bcl = np.vstack([B @ Dw, Bw])
    Ccl_y = np.hstack([C, np.zeros((C.shape[0], Ac.shape[0]))])
    Ccl_u = np.hstack([Dc @ C, Cc])
    return Acl, Bcl, Ccl_y, Ccl_u, Dw


def test_lip100_controller_is_the_books_3_62_3_63():
    s = load("inverted_pendulum")
    A, B, C, D = plant_mats(s)
    ctl = s["controller"]
    assert ctl["feedback"] == "positive"
    Ed = B                                                     # (3.57)
    L1, L2 = LIP_L[:4], LIP_L[4:]
    Ac = np.block([[A - B @ LIP_K - L1 @ C, Ed - B], [-L2 @ C, np.zeros((1, 1))]])
    assert np.allclose(mat(ctl["A"]), Ac, rtol=1e-9, atol=1e-9)
    assert np.array_equal(mat(ctl["B"]), LIP_L)
    assert np.array_equal(mat(ctl["C"]), np.hstack([-LIP_K, [[-1.0]]]))
    assert not mat(ctl["D"]).any()
    assert np.allclose(mat(ctl["Bw"]), np.vstack([B * LIP_V, [[0.0]]]), rtol=1e-12, atol=0)
    assert np.array_equal(mat(ctl["Dw"]), [[LIP_V]])


def test_lip100_closed_loop_is_stable():
    s = load("inverted_pendulum")
    A, B, C, D = plant_mats(s)
    Acl, Bcl, Ccl_y, Ccl_u, Dw = _lip_closed_loop(A, B, C, s["controller"])
    e = np.linalg.eigvals(Acl)
    assert e.real.max() < -4.0, f"closed loop not stable: {np.sort_complex(e)}"
    # separation (3.64): eig(A - B K) (derived: -5.412 +/- 0.484j, -4.086 +/- 0.270j) and the augmented observer,
    # whose eigenvalues are the poles stated in the book, -6, -6.5, -7, -7.5 (and -7.8).
    match_eigs(e, [-5.4124 + 0.4844j, -5.4124 - 0.4844j, -4.0855 + 0.2704j, -4.0855 - 0.2704j,
                   -6.0, -6.5, -7.0, -7.5, -7.8], rtol=0, atol=2e-3)
    # V = -2.1 = K[0] makes the DC gain from w to y_r equal to 1 (derived)
    G0 = -Ccl_y @ np.linalg.solve(Acl, Bcl)
    assert np.allclose(G0.ravel(), [1.0, 0.0, 0.0], atol=1e-9)
    # The assumed reference (sine, amplitude 1, 0.05 Hz) needs |u| <= 0.1, Example 9.3's delta_u,inf (seed
    # line 10168). Simulated with exact ZOH at ts.
    inp = s["simulation"]["input"]
    ts = float(s["plant"]["ts"])
    Ad, Bd = zoh(Acl, Bcl, ts)
    t = np.arange(0.0, float(s["simulation"]["duration"]), ts)
    w = float(inp["amplitude"][0]) * np.sin(2 * np.pi * float(inp["frequency"]) * t)
    x = np.zeros(Acl.shape[0])
    umax = 0.0
    for wk in w:
        umax = max(umax, abs((Ccl_u @ x + Dw.ravel() * wk)[0]))
        x = Ad @ x + Bd.ravel() * wk
    assert umax <= 0.1


# ---- vehicle lateral dynamics (Sec. 3.7.4) ---------------------------------------------------------

# Table 3.4, and v_ref = 50 m/s (the table prints the unit km/h)
VEH = dict(m=1630.0 + 220.0, lV=1.52931, lH=1.53069, Iz=3870.0, CV=103600.0, CH=179000.0, v=50.0, k=1.7278)


def _vehicle(CV, CH, m, lV, lH, Iz, v, **_):
    """(3.74)-(3.75), with A12 over m v^2 and A22 with l_V^2 C_aV (both corrected)."""
    A = np.array([[-(CV + CH) / (m * v), (lH * CH - lV * CV) / (m * v ** 2) - 1],
                  [(lH * CH - lV * CV) / Iz, -(lV ** 2 * CV + lH ** 2 * CH) / (Iz * v)]])
    B = np.array([[CV / (m * v)], [lV * CV / Iz]])
    C = np.array([[-(CV + CH) / m, (lH * CH - lV * CV) / (m * v)], [0, 1]])
    D = np.array([[CV / m], [0]])
    return A, B, C, D


def test_vehicle_parametric_model_reproduces_3_76():
    s = load("vehicle_lateral")
    A, B, C, D = plant_mats(s)
    Ap, Bp, Cp, Dp = _vehicle(**VEH)
    printed = {"A": [["-3.0551", "-0.9750"], ["29.8597", "-3.4196"]], "B": [["1.12"], ["40.9397"]],
               "C": [["-152.7568", "1.2493"], ["0", "1"]], "D": [["56"], ["0"]]}
    for key, M, P in (("A", A, Ap), ("B", B, Bp), ("C", C, Cp), ("D", D, Dp)):
        assert_printed(P, printed[key], f"(3.74)-(3.75) {key} at v = 50")
        assert_printed(M, printed[key], f"spec {key}")
    # draft reference_checks (derived): eig(A) = -3.23735 +/- 5.39259j
    match_eigs(np.linalg.eigvals(A), [-3.23735 + 5.39259j, -3.23735 - 5.39259j], rtol=0, atol=1e-4)


def test_vehicle_zoh_reproduces_3_77():
    s = load("vehicle_lateral")
    A, B, C, D = plant_mats(s)
    Ad, Bd = zoh(A, B, float(s["plant"]["ts"]))
    assert_printed(Ad, [["0.6333", "-0.0672"], ["2.0570", "0.6082"]], "A_d (3.77)")
    assert_printed(Bd, [["-0.0653"], ["3.4462"]], "B_d (3.77)")


def test_vehicle_polytope_is_the_cornering_stiffness_segment():
    s = load("vehicle_lateral")
    A, B, C, D = plant_mats(s)
    v1, v2 = s["uncertainty"]["polytopic"]["vertices"]
    # vertex 2 = nominal (dC_aV = 0)
    for key, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        assert np.array_equal(mat(v2[key]), M), key
    # vertex 1 = nominal + dC_aV * per-unit matrices of (3.80), dC_aV = -10000, C_aH = k C'_aV (3.79)
    P = VEH
    m, lV, lH, Iz, v, k = P["m"], P["lV"], P["lH"], P["Iz"], P["v"], P["k"]
    per = {"A": np.array([[-(1 + k) / (m * v), (k * lH - lV) / (m * v ** 2)],
                          [(k * lH - lV) / Iz, -(lV ** 2 + k * lH ** 2) / (Iz * v)]]),
           "B": np.array([[1 / (m * v)], [lV / Iz]]),
           "C": np.array([[-(1 + k) / m, (k * lH - lV) / (m * v)], [0, 0]]),
           "D": np.array([[1 / m], [0]])}
    for key, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        got = (mat(v1[key]) - M) / -10000.0
        assert np.allclose(got, per[key], rtol=1e-4, atol=1e-4 * np.abs(per[key]).max()), key
    # and vertex 1 is the parametric model at C'_aV = 93600 (to the rounding of (3.76))
    A9, B9, C9, D9 = _vehicle(**dict(VEH, CV=93600.0, CH=k * 93600.0))
    for key, M in (("A", A9), ("B", B9), ("C", C9), ("D", D9)):
        assert np.allclose(mat(v1[key]), M, rtol=0, atol=1e-4), key


def test_vehicle_noise_and_example_7_1_kalman_gain():
    s = load("vehicle_lateral")
    A, B, C, D = plant_mats(s)
    ts = float(s["plant"]["ts"])
    R = mat(s["noise"]["measurement"]["covariance"])
    # Table 3.5 "nominal" standard deviations: a_y 0.05 m/s^2, yaw rate 0.2 deg/s -> variances
    assert np.allclose(np.diag(R), [0.05 ** 2, np.deg2rad(0.2) ** 2], rtol=1e-3) and R[0, 1] == R[1, 0] == 0
    Bw, Qw = mat(s["noise"]["process"]["B"]), mat(s["noise"]["process"]["covariance"])
    Ad, Ew = zoh(A, Bw, ts)
    assert_printed(Ew, [["-0.0653"], ["3.4462"]], "E_eta = B_d (3.77)")
    assert float(Qw[0, 0]) == 0.0012                                     # Example 7.1
    # Example 7.1 (seed lines 5938-5949): steady-state Kalman FILTER gain L = X C'(C X C' + R)^-1 (ch07
    # digest), printed L = [[-0.0025, -0.0086], [0.0122, 0.9487]]
    X = sl.solve_discrete_are(Ad.T, C.T, Ew @ Qw @ Ew.T, R)
    L = X @ C.T @ np.linalg.inv(C @ X @ C.T + R)
    assert np.allclose(L, [[-0.0025, -0.0086], [0.0122, 0.9487]], atol=2e-4)


def test_vehicle_faults_and_disturbances():
    s = load("vehicle_lateral")
    # (3.81): E_f = [0 0 B], F_f = [I2 D] -> f1, f2 sensors, f3 enters like an input fault
    assert [(f["kind"], f.get("output", f.get("input"))) for f in s["faults"]] == [
        ("sensor", "a_y"), ("sensor", "r_meas"), ("actuator", "delta_L")]
    d = s["disturbances"][0]
    assert np.array_equal(mat(d["B"]), [[1, 0, 0], [0, 1, 0]]) and np.array_equal(mat(d["D"]), [[0, 0, 1], [0, 0, 0]])
    assert float(d["bound"]["l2"]) == 0.046                               # Example 11.2


# ---- EHSA (Sec. 3.7.5) -----------------------------------------------------------------------------

EHSA_L = np.array([[-9.2418e-05, 3.0326e+03], [1.6676e-03, 7.1992e+04], [5.6e-07, -19.116],
                   [3.2451e+04, -1.02e+12], [-1.8795e-07, 1.262e+03]])   # Sec. 3.7.5 / Example 5.2, printed


def test_ehsa_eigenvalues_and_lcf_gain():
    s = load("ehsa")
    A, B, C, D = plant_mats(s)
    # printed eig(A): -35101, -1143.1, -442.3 +/- 331.7j, 0.0 (derived -35101.5, -1142.5, -442.3 +/- 332.2j, ~0)
    match_eigs(np.linalg.eigvals(A), [-35101.0, -1143.1, -442.3 + 331.7j, -442.3 - 331.7j, 0.0], rtol=2e-3, atol=1e-3)
    L = mat(book_gain(s))
    assert np.array_equal(L, EHSA_L)
    # printed eig(A - LC): -38611, -1257.4, -486.5 +/- 364.9j, -30000
    match_eigs(np.linalg.eigvals(A - L @ C), [-38611.0, -1257.4, -486.5 + 364.9j, -486.5 - 364.9j, -30000.0],
               rtol=2e-3)
    assert np.array_equal(C, [[0, 0, 0, 1, 0], [0, 0, 0, 0, 1]])         # corrected (second row printed with 4 entries)


def test_ehsa_numbers_follow_from_table_3_7():
    s = load("ehsa")
    A, B, C, D = plant_mats(s)
    # Table 3.7: k_sv = 0.111125 m/A, m_p = 7 kg, A_p = 8.5348e-3 m^2. omega_sv = 2 pi 88 rad/s and d_sv = 0.8
    # are the upper ends of the printed ranges [60, 88] Hz and [0.7, 0.8] (derived: they reproduce A and B).
    w, dsv, ksv, mp, Ap = 2 * np.pi * 88.0, 0.8, 0.111125, 7.0, 8.5348e-3
    assert_printed([[-2 * dsv * w, -w ** 2, Ap / mp]], [["-884.67", "-3.06e+05", "1.219e-03"]], "A entries")
    assert (A[0, 0], A[0, 2], A[1, 3]) == (-884.67, -3.06e5, 1.219e-3)
    assert_printed([[ksv * w ** 2]], [["3.3973e+04"]], "B = k_sv omega_sv^2")
    Ed = mat(s["disturbances"][0]["B"])
    assert_printed(Ed.T, [["0", "-0.1429", "0", "0", "0"]], "E_d (3.83)")
    assert abs(Ed[1, 0] + 1 / mp) < 1e-4
    assert float(s["disturbances"][0]["bound"]["l2"]) == 2.0            # Example 9.2
    assert "uncertainty" not in s     # the structure of the polytope (Table 3.8) is lost in the source


# ---- DC motor DR300 (Sec. 3.7.1) -------------------------------------------------------------------

def _dc_tfs(s):
    gu = 8.75 / ((1 + 1.225 * s) * (1 + 0.03 * s) * (1 + 0.005 * s))       # (3.50)
    gd = -31.07 / (s * (1 + 0.005 * s))                                    # (3.50)
    return gu, gd


def test_dc_motor_realisation_reproduces_3_50():
    s = load("dc_motor")
    A, B, C, D = plant_mats(s)
    # Examples 9.1/9.6 use G_yu only, with the measurement disturbance 0.01 d; no load torque is declared
    assert [g["name"] for g in s["disturbances"]] == ["d_meas"]
    for w in np.logspace(-2, 4, 25):
        g = freq_resp(A, B, C, D, 1j * w)[0, 0]
        gu, _ = _dc_tfs(1j * w)
        assert abs(g - gu) <= 1e-9 * abs(gu), f"G_yu at w = {w}"
    # monic form (derived; Example 5.9 prints b0 = 47619, a1 = 6857.1, a0 = 5442.2 and a2 = 234.0136, a typo for
    # 234.1497)
    poly = np.poly(A)
    assert_printed([poly[2:]], [["6857.1", "5442.2"]], "a1, a0 (Example 5.9)")
    assert abs(poly[1] - 234.1497) < 1e-4
    b0 = 8.75 / (1.225 * 0.03 * 0.005)
    assert abs(b0 - 47619.05) < 0.01
    dc = freq_resp(A, B, C, D, 0.0)[0, 0]   # static gain 8.75 of G_yu
    assert abs(dc - 8.75) < 1e-9


def test_dc_motor_closed_loop_with_pi_reproduces_3_52():
    s = load("dc_motor")
    A, B, C, D = plant_mats(s)
    # PI (3.51): u = K(s)(w - y), K = 1.6 (1 + 1.225 s)/s = 1.96 + 1.6/s  ->  xk' = e, u = 1.6 xk + 1.96 e
    Ak, Bk, Ck, Dk = 0.0, 1.0, 1.6, 1.96
    Acl = np.block([[A - Dk * B @ C, Ck * B], [-Bk * C, np.array([[Ak]])]])
    Bw = np.vstack([Dk * B, [[Bk]]])
    Ccl = np.hstack([C, [[0.0]]])
    for w in np.logspace(-2, 3, 16):
        z = 1j * w
        den = z * (1 + 0.03 * z) * (1 + 0.005 * z) + 14.0                       # (3.52)
        gw = freq_resp(Acl, Bw, Ccl, np.zeros((1, 1)), z)[0, 0]
        assert abs(gw - 14.0 / den) <= 1e-9 * abs(14.0 / den), f"G_yw at w = {w}"
    # closed-loop denominator of (3.52) expanded: 1.5e-4 s^3 + 0.035 s^2 + s + 14
    assert np.allclose(np.polyadd(np.polymul([1, 0], np.polymul([0.03, 1], [0.005, 1])), [14.0]),
                       [1.5e-4, 0.035, 1.0, 14.0])


def test_dc_motor_faults_and_uncertainty():
    s = load("dc_motor")
    A, B, C, D = plant_mats(s)
    f = {x["name"]: x for x in s["faults"]}
    assert f["f_A"]["kind"] == "actuator" and f["f_S1"]["kind"] == "sensor"
    assert np.array_equal(mat(f["f_S2"]["C"]), C) and f["f_S2"]["range"] == [-1.0, 0.0]   # (3.53), f_S2 in [-1, 0]
    nb = s["uncertainty"]["norm_bounded"]
    # Example 9.1: b0 + Delta, |Delta| <= 100 -> dB = B Delta / b0, i.e. E = B / b0
    b0 = 8.75 / (1.225 * 0.03 * 0.005)
    assert np.allclose(mat(nb["E"]) * b0, B, rtol=1e-9)
    assert float(nb["bound"]) == 100.0 and np.array_equal(mat(nb["H"]), [[1.0]])
    d_meas = s["disturbances"][0]
    assert np.array_equal(mat(d_meas["D"]), [[0.01]]) and float(d_meas["bound"]["l2"]) == 1.8   # Example 9.1
    assert float(s["evaluation"]["window"]) == 10.0                                          # Example 9.1


# ---- the fdi loader accepts every benchmark ---------------------------------------------------------

@pytest.mark.parametrize("name", BENCHMARKS)
def test_benchmark_loads_with_load_spec(name):
    from fdi_cli.model.plant import Plant
    from fdi_cli.spec import load_spec

    spec = load_spec(SPECS / f"{name}.yaml")
    raw = load(name)
    A, B, C, D = plant_mats(raw)
    assert isinstance(spec.plant, Plant)
    assert spec.name == name
    assert (spec.plant.n, spec.plant.ku, spec.plant.m) == (A.shape[0], B.shape[1], C.shape[0])
    assert np.allclose(spec.plant.A, A) and np.allclose(spec.plant.C, C)
    assert list(spec.plant.fault_names) == [f["name"] for f in raw["faults"]]
    assert spec.plant.kd == sum(mat(d["B"]).shape[1] for d in raw.get("disturbances", []))


def test_loaded_lip100_controller_closes_a_stable_loop():
    """The loader's controller (normalised to u = C x_c + D y_m + Dw w) gives the same stable closed loop."""
    from fdi_cli.spec import load_spec

    spec = load_spec(SPECS / "inverted_pendulum.yaml")
    p, c = spec.plant, spec.controller
    assert c is not None
    Cm = p.C[list(c.measured), :]
    Acl = np.block([[p.A + p.B @ c.D @ Cm, p.B @ c.C], [c.B @ Cm, c.A]])
    assert np.linalg.eigvals(Acl).real.max() < -4.0
    raw = load("inverted_pendulum")
    A, B, C, D = plant_mats(raw)
    want = np.sort_complex(np.linalg.eigvals(_lip_closed_loop(A, B, C, raw["controller"])[0]))
    assert np.allclose(np.sort_complex(np.linalg.eigvals(Acl)), want, atol=1e-8)
