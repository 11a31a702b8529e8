"""`fdi check`: structural analysis of a plant in one JSON-serialisable dict.

Keys of the contract: ``faults``, ``detectable``, ``isolable``, ``identifiable``, ``signatures``
({"weak", "strong"}); extra keys carry the deciding numbers of every verdict.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.analysis.channels import ScaledPlant
from fdi_cli.analysis.decoupling import parity_existence, puidp, uio_conditions
from fdi_cli.analysis.detectability import detectability
from fdi_cli.analysis.identifiability import identifiability_report
from fdi_cli.analysis.isolability import isolability
from fdi_cli.analysis.realisation import reduction_warning, structural_realisation
from fdi_cli.analysis.signatures import DecouplingEngine, fault_signatures
from fdi_cli.errors import FdiError
from fdi_cli.numerics.linalg import rank_info
from fdi_cli.numerics.stability import is_stable


def _plant_summary(plant, sp: ScaledPlant) -> dict:
    """The spec's plant (eigenvalues, stability, observability) and the scaling of the structural tests."""
    from fdi_cli.numerics.staircase import observability_staircase

    ev = np.linalg.eigvals(plant.A) if plant.n else np.zeros(0, complex)
    stable = is_stable(ev, plant.discrete)
    _, _, rho = observability_staircase(plant.A, plant.C)
    obs_rank = int(sum(rho))
    return {"n": plant.n, "m": plant.m, "ku": plant.ku, "kd": plant.kd, "kf": plant.kf,
            "domain": plant.domain, "ts": plant.ts, "stable": stable,
            "eigenvalues": [[float(x.real), float(x.imag)] for x in ev],
            "observable": obs_rank == plant.n, "observability_rank": obs_rank,
            "scaling": {"alpha": float(sp.alpha), "state_scale_decades": float(np.ptp(np.log10(sp.t))) if sp.t.size else 0.0}}


def check_plant(plant, frequencies=None, groups=None, u0=None, rtol: float | None = None,
                points: int = 5, seed: int = 0) -> dict:
    """Structural detectability, isolability, identifiability, decoupling existence and achievable
    fault signatures of ``plant`` (Ding 2008, Ch. 4, Ch. 6, Sec. 13.1).

    Parameters
    ----------
    plant : Plant
    frequencies : sequence of float, optional
        ω [rad/s] for the strong signatures (default DC: s = 0 / z = 1).
    groups : list of list of str, optional
        Fault groups to test for isolability and identifiability (Example 4.2 strategy).
    u0 : array, optional
        Constant input for weak isolability (Thm 4.5).
    rtol : float, optional
        Relative rank tolerance on scaled data (default 1e-9).
    """
    rt = 1e-9 if rtol is None else float(rtol)
    names = list(plant.fault_names)
    if len(set(names)) != len(names):
        from fdi_cli.errors import SpecError

        raise SpecError("faults", f"duplicate fault names {names}")
    work, reduction = structural_realisation(plant, rt)
    sp = ScaledPlant(work, rt)
    warnings = []
    summary = _plant_summary(plant, sp)
    if reduction_warning(reduction):
        warnings.append(reduction_warning(reduction))
    if not summary["stable"]:
        warnings.append("plant is unstable: structural results hold; designs need a stabilising observer gain")
    if not summary["observable"]:
        warnings.append(f"(C, A) is not observable (rank {summary['observability_rank']} < n = {plant.n})")
    det = detectability(work, rt, points, seed)
    for nm, d in det.items():
        if not d["detectable"]:
            warnings.append(f"fault '{nm}' is not detectable (G ≡ 0): it enters nowhere the outputs see")
    iso = isolability(work, sp, groups, u0, rt, points, seed)
    ident = identifiability_report(work, groups, rt, points, seed)
    pu = puidp(work, rt, points, seed)
    try:
        par = parity_existence(work, rt)
    except (FdiError, np.linalg.LinAlgError) as exc:  # report, never crash the check
        par = {"error": str(exc), "solvable": None}
    uio = uio_conditions(plant, rt)  # a full-order observer of the spec's realisation (Sec. 6.3)
    warnings.extend(uio.get("warnings", []))
    eng = DecouplingEngine(sp, points, seed)
    sig = fault_signatures(sp, frequencies, points, seed, engine=eng)
    warnings.extend(sig.notes)
    if par.get("solvable") is not None and pu.get("solvable") is not None and par["solvable"] != pu["solvable"]:
        warnings.append("parity rank test (6.12) and Rosenbrock test (Thm 6.2) disagree (Thm 6.4 says they "
                        "must agree): the rank decisions differ (ill-conditioned pencil); the Rosenbrock verdict is used")
    # per-fault detectability after decoupling d from the signature engine
    free = sig.free_signature
    det_dec = {nm: bool(free is not None and free[i] == "1") for i, nm in enumerate(names)}
    removed = [nm for nm in names if det[nm]["detectable"] and work.kd and not det_dec[nm]]
    if removed and free is not None:
        warnings.append(f"decoupling d removes fault(s) {', '.join(removed)}: every residual decoupled from d is "
                        "blind to them (they reach the outputs only through the directions of d; Ding 2008, Thm 6.2 "
                        "per fault); an exactly decoupling design cannot detect them, a robust (approximate) one can")
    dup = _duplicate_columns(work, rt)
    if dup:
        warnings.append("faults with identical channels (cannot be isolated): " + "; ".join("/".join(d) for d in dup))
    result = {
        "faults": names,
        "detectable": {nm: bool(det[nm]["detectable"]) for nm in names},
        "isolable": bool(iso["isolable"]),
        "identifiable": bool(ident["all"]["identifiable"]),
        "signatures": {"weak": sig.weak, "strong": sig.strong},
        "detectable_decoupled": det_dec,
        "plant": summary,
        "structural_realisation": reduction,
        "detectability": det,
        "isolability": iso,
        "identifiability": ident,
        "decoupling": {"puidp": pu, "parity": par, "uio": uio},
        "signature_details": sig.to_dict(),
        "strong_at": "dc" if frequencies is None else [float(w) for w in frequencies],
        "rtol": rt,
        "points": points,
        "seed": seed,
        "warnings": warnings,
    }
    return _jsonable(result)


def _duplicate_columns(plant, rtol):
    out = []
    add = [f for f in plant.faults if f.additive]
    for i in range(len(add)):
        for j in range(i + 1, len(add)):
            a = np.vstack(plant.fault_columns(add[i]))
            b = np.vstack(plant.fault_columns(add[j]))
            if np.any(a) and rank_info(np.hstack([a, b]), rtol).rank <= 1:
                out.append((add[i].name, add[j].name))
    return out


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return None if np.isnan(v) else v  # ±inf: null in the JSON text (report.jsonout.finite_json)
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


def format_check_table(result: dict) -> str:
    """A terminal table of a :func:`check_plant` result."""
    names = result["faults"]
    lines = []
    p = result.get("plant", {})
    lines.append(f"plant: n={p.get('n')} m={p.get('m')} ku={p.get('ku')} kd={p.get('kd')} "
                 f"{p.get('domain')}  stable={p.get('stable')}  observable={p.get('observable')}")
    red = result.get("structural_realisation") or {}
    if red.get("reduced"):
        lines.append(f"structural tests on the minimal realisation of the d and f channels: {red['n_structural']} of "
                     f"{red['n']} states (see the warnings)")
    w = max([len(n) for n in names] + [5])
    det = result.get("detectability", {})
    dd = result.get("detectable_decoupled", {})
    single = result.get("identifiability", {}).get("single", {})
    hdr = f"{'fault':<{w}}  {'kind':<28} {'detect':>6} {'d-decoup':>8} {'ident':>5}  excitation"
    lines += [hdr, "-" * len(hdr)]
    for nm in names:
        d = det.get(nm, {})
        exc = "needs u≠0" if d.get("needs_excitation") else "-"
        lines.append(f"{nm:<{w}}  {d.get('kind', ''):<28} {_yn(result['detectable'].get(nm)):>6} "
                     f"{_yn(dd.get(nm)):>8} {_yn(single.get(nm)):>5}  {exc}")
    iso = result.get("isolability", {})
    lines.append("")
    lines.append(f"isolable (all faults): {_yn(result['isolable'])}   rank [G_f1 … G_fl] = {iso.get('rank_all')} vs "
                 f"Σ rank G_fi = {iso.get('sum_of_ranks')} (Thm 4.2: isolable iff equal and every G_fi ≠ 0)")
    undetectable = [nm for nm in names if result["detectable"].get(nm) is False]
    if undetectable and iso.get("rank_all") == iso.get("sum_of_ranks"):
        lines.append(f"  not detectable, so not isolable: {', '.join(undetectable)} (G_fi ≡ 0)")
    claim = iso.get("claim_l_le_m", {})
    if claim.get("holds") is False:
        lines.append(f"  {claim['l']} faults > {claim['m']} outputs: not all can be isolated if they are additive "
                     "(l ≤ m is necessary for additive faults)")
    if iso.get("non_isolable_pairs"):
        lines.append("  not isolable pairs: " + ", ".join("(" + ",".join(pr) + ")" for pr in iso["non_isolable_pairs"]))
    for g, v in iso.get("groups", {}).items():
        lines.append(f"  group {g}: isolable {_yn(v['isolable'])}")
    lines.append(f"identifiable (all faults): {_yn(result['identifiable'])}")
    dec = result.get("decoupling", {})
    pud = dec.get("puidp", {})
    lines.append(f"decoupling from d (Thm 6.2): {_yn(pud.get('solvable'))}   rank[P_fd] = {pud.get('rosenbrock_fd')} "
                 f"vs rank[P_d] = {pud.get('rosenbrock_d')}")
    par = dec.get("parity", {})
    if par.get("min_order") is not None:
        lines.append(f"  parity test (6.12): minimum order s = {par['min_order']} (σ_min={par.get('sigma_min')}, "
                     f"σ_max={par.get('sigma_max')}, bound {par.get('bound_theorem_6_3')})")
    uio = dec.get("uio", {})
    lines.append(f"  UIO (Thm 6.11): {_yn(uio.get('exists'))}")
    lines.append("")
    lines.extend(_signature_table(names, result.get("signatures", {}), result.get("strong_at", "dc"),
                                  pud.get("solvable")))
    for wmsg in result.get("warnings", []):
        lines.append("warning: " + wmsg)
    return "\n".join(lines)


#: signatures listed row by row in the terminal table (the JSON has them all)
SIGNATURE_ROWS_SHOWN = 40


def _signature_table(names, sig: dict, strong_at, decouplable) -> list[str]:
    """Achievable fault signatures as a 0/1 table: one row per signature, one column per fault."""
    weak, strong = sig.get("weak", []), set(sig.get("strong", []))
    at = "DC" if strong_at == "dc" else "ω = " + ", ".join(f"{w:g}" for w in strong_at)
    if not weak:
        why = "no residual is decoupled from d" if decouplable is False else "no residual decoupled from d sees a fault"
        return [f"achievable signatures: none ({why})"]
    lines = [f"achievable signatures: {len(weak)} ({len(strong)} also strong, i.e. nonzero at {at}); 1 = the "
             "residual sees the fault, 0 = decoupled from it"]
    w = [max(len(n), 1) for n in names]
    lines.append("  " + " ".join(f"{n:>{k}}" for n, k in zip(names, w)))
    for s in weak[:SIGNATURE_ROWS_SHOWN]:
        lines.append("  " + " ".join(f"{b:>{k}}" for b, k in zip(s, w)) + ("   strong" if s in strong else "   weak only"))
    if len(weak) > SIGNATURE_ROWS_SHOWN:
        lines.append(f"  … {len(weak) - SIGNATURE_ROWS_SHOWN} more (fdi check --json lists all)")
    return lines


def _yn(v):
    return "yes" if v is True else "no" if v is False else "-"


__all__ = ["check_plant", "format_check_table"]
