"""Constant faults through a transmission zero at DC: the warning every fault identification filter gives.

If Ḡ_f = (A, E_f, C, F_f) has an invariant zero at DC (s = 0, z = 1 for discrete plants) with input direction
[x₀; v] ([A − λI, E_f; C, F_f] [x₀; v] = 0 at λ = DC), a constant fault f = v·c produces no steady-state output
change. No stable filter R can then estimate it: the estimate of a constant fault along v fades to 0, whatever the
method (Ding 2008, Sec. 14.1, Cor. 14.1, and Sec. 14.2: the zeros of G_yf limit identification).
A design whose target asks for constant faults (a target with a nonzero DC gain: f itself, a low-pass filtered
f, or a weighting w with w(DC) ≠ 0) is warned about, naming the zero and the faults along v. Methods whose
conditions exclude such a zero (fid-pfi, fid-two-step, fid-derivative, fid-uio: stable zeros) refuse instead,
naming it.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.design.identification.scalar_tf import freq_grid
from fdi_cli.numerics.defaults import defaults
from fdi_cli.numerics.timedomain import TimeDomain


def _target_dc(w, dom: TimeDomain):
    """(|w(DC)|, max |w| over a frequency grid) of the target weighting; (1, 1) for w = None (f itself)."""
    if w is None:
        return 1.0, 1.0
    num, den = (np.atleast_1d(np.asarray(p, float)) for p in w)
    pts = dom.boundary_points(freq_grid(dom.ts, 50))
    w_dc = abs(complex(np.polyval(num, dom.dc) / np.polyval(den, dom.dc)))
    return w_dc, max(w_dc, float(np.max(np.abs(np.polyval(num, pts) / np.polyval(den, pts)))))


def dc_zero_warnings(plant, faults, method: str, w=None, zeros=None) -> list[str]:
    """The warning for identifying constant faults through a transmission zero of Ḡ_f at DC (module docstring).

    A zero counts as at DC within ``zero_stability`` × max(1, ρ(A)); a fault is named when its entry of the
    zero's input direction is at least ``fault_gain_rtol`` of the largest; the target asks for constant faults
    when |w(DC)| > ``fault_gain_rtol`` × max |w|.

    Parameters
    ----------
    plant : Plant
    faults : list
        The identified additive faults (columns of E_f, F_f).
    method : str
        Method name for the message.
    w : tuple, optional
        The target weighting (num, den) in the plant's domain; None when the target is f itself (or f
        through a filter of unit DC gain).
    zeros : ndarray, optional
        The invariant zeros of (A, E_f, C, F_f) on those columns, when the caller has them.

    Returns
    -------
    list of str
        One warning naming the zero and the faults, or none.
    """
    from fdi_cli.numerics.zeros import invariant_zeros

    n, cols = plant.n, [f.column for f in faults]
    if not n or not cols:
        return []
    A, Ef, C, Ff = plant.A, plant.Ef[:, cols], plant.C, plant.Ff[:, cols]
    z = np.asarray(invariant_zeros(A, Ef, C, Ff) if zeros is None else zeros, complex)
    dom = TimeDomain.of(plant.discrete, plant.ts)
    dc = dom.dc
    sc = max(1.0, float(np.max(np.abs(np.linalg.eigvals(A)))))
    near = z[np.abs(z - dc) <= defaults["zero_stability"] * sc]
    w_dc, w_peak = _target_dc(w, dom)
    if not near.size or w_dc <= defaults["fault_gain_rtol"] * w_peak:
        return []
    P = np.block([[A - dc * np.eye(n), Ef], [C, Ff]])
    fpart = np.abs(np.linalg.svd(P)[2][-1, n:])  # the zero's input direction: P(DC) [x; f] = 0
    hit = [f.name for f, v in zip(faults, fpart) if v >= defaults["fault_gain_rtol"] * max(fpart.max(), 1e-300)]
    asks = (f"the weighting asks for constant faults (|w(DC)| = {w_dc:.3g})" if w is not None
            else "the estimate is meant to follow a constant fault")
    return [f"{method}: Ḡ_f has a transmission zero at DC ({dom.dc_label}: {complex(near[0]).real:.3g}) in the direction of "
            f"fault(s) {', '.join(hit) or '(not resolved)'} while {asks}: no stable filter identifies a constant "
            "fault there, its estimate fades to 0; identify a band that excludes DC (a weighting with w(DC) = 0) "
            "or measure that fault otherwise"]
