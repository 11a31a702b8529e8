"""The default γ search of the designs whose LMI is feasible on a ray γ ≥ γ_min (Ding 2008, Sec. 8.4.2: the
robustness bound γ of (8.44) enters the bounded real lemma linearly, and a point feasible at γ stays feasible at
every γ' > γ): bracketing, then bisection, of the smallest γ with a verified solution, within a work budget.

The search itself adds nothing to the book's design: it only picks the γ that the book leaves to the user. Its
numerics follow the monotonicity: a verified solution at γ certifies every larger γ, so the search never re-solves
above a feasible value (no solve can fail there); a failed probe below it is reported as "no verified solution"
(infeasible or numerically refused — the solvers do not tell the two apart reliably)."""

from __future__ import annotations

import math

from fdi_cli.design.robust.budget import expired, timed
from fdi_cli.errors import NumericsError, TimeLimitError

#: default ``solve_budget`` of the γ search: at most this many LMI solves (the estimate included). With the direct
#: estimate it ends after 3 on the closed-loop multi-model test (n = 6, 7 models); without, the bracketing by factors
#: 2, 4, 16, 256 and the bisection to a 1 % bracket need about 8 from a start within a factor of 100
SEARCH_BUDGET = 10


def smallest_feasible(probe, guess: float, rtol: float, ctx: dict, step: float = 2.0) -> dict:
    """Smallest γ at which ``probe(γ)`` returns a verified solution, for a feasibility monotone in γ.

    Parameters
    ----------
    probe : callable (γ) -> object
        The design at γ; raises NumericsError when no solver returns a verified solution, TimeLimitError when the
        wall-clock cap cut its solve (then the search ends; the cut γ is not taken as infeasible, nor listed).
    guess : float
        The first γ tried (> 0).
    rtol : float
        Relative width of the final bracket: the search ends when hi ≤ lo (1 + rtol).
    ctx : dict
        The work budget and wall-clock cap (:func:`fdi_cli.design.robust.budget.expired`; the probes are counted and
        timed as kind "probe" by :func:`fdi_cli.design.robust.budget.timed`).
    step : float
        First factor of the bracketing; it is squared after every probe on the same side (2, 4, 16, …).

    Returns
    -------
    dict
        ``gamma`` (the smallest feasible γ found, inf if none), ``result`` (its probe's return, None if none),
        ``bracket`` ([lo, hi]: lo the largest γ without a verified solution, 0 if none was tried), ``probes``
        (the γ tried, in order), ``feasible`` (whether each verified) and ``converged`` (hi ≤ lo (1 + rtol)).
    """
    lo, hi, best = 0.0, math.inf, None
    probes, feasible = [], []
    g, fac, last = float(guess), float(step), None
    while True:
        try:
            r = timed(ctx, "probe", probe, g)
            ok = True
        except TimeLimitError:
            converged = math.isfinite(hi) and lo > 0 and hi <= lo * (1 + rtol) * (1 + 1e-12)
            break
        except NumericsError:
            r, ok = None, False
        probes.append(g)
        feasible.append(ok)
        if ok:
            hi, best = g, r
        else:
            lo = max(lo, g)
        converged = math.isfinite(hi) and lo > 0 and hi <= lo * (1 + rtol) * (1 + 1e-12)  # rounding of the steps
        if converged or expired(ctx, "probe", reserve=best is not None):
            break
        fac = fac * fac if last == ok else fac  # the same side again: a wider step
        last = ok
        g = math.sqrt(lo * hi) if lo > 0 and math.isfinite(hi) else (g / fac if ok else g * fac)
    return {"gamma": hi, "result": best, "bracket": [lo, hi], "probes": probes, "feasible": feasible,
            "converged": converged}
