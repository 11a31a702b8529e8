"""Plain-language descriptions of the verification and existence numbers (a design's ``checks``) for the report."""

from __future__ import annotations

#: check name → what it measures (Ding 2008 section where the condition comes from)
CHECK_DESCRIPTIONS = {
    "gain": "how the observer gain L was obtained (riccati: Kalman/Riccati gain; place: pole placement; "
            "given: the spec's L)",
    "known_input_decoupling": "relative ‖R_u‖ of the generator with the plant (≈ 0: r does not depend on u)",
    "Rd_relative": "relative ‖R_d‖ of the generator with the plant (≈ 0: r is decoupled from d)",
    "luenberger_TA_GT_LC": "relative residual of the Luenberger condition T A − G T = L C (Sec. 5.2)",
    "output_vC_wT": "relative residual of the output condition v C = w T (Sec. 5.2)",
    "output_wT_vC": "relative residual of the output condition w T = v C (Sec. 5.2)",
    "output_VC_WT": "relative residual of the output condition V C = W T (Sec. 5.2)",
    "TEd_LFd_relative": "relative residual of the decoupling condition T E_d = L F_d (Sec. 6.2)",
    "vs_Hos_relative": "relative residual of v_s H_o,s = 0: the parity vectors annihilate the observability matrix "
                       "(Sec. 5.6)",
    "vs_Hds_relative": "relative residual of v_s H_d,s = 0: the parity vectors annihilate the disturbance (Sec. 6.3)",
    "order_s": "order s of the parity relation or observer",
    "sigma_min": "smallest observability index σ_min: the lowest order with a parity vector (Cor. 5.1)",
    "sigma_max": "largest observability index σ_max (σ_min + σ_max bounds the decoupled order, Thm 6.3)",
    "bound_theorem_6_3": "upper bound of the order searched for a decoupled residual (Thm 6.3)",
    "parity_shift": "shift of A used to condition the parity matrices (transfer unchanged)",
    "search_bound": "largest order searched",
    "time_scale_alpha": "time scaling α of the parity matrices (numerical conditioning; transfer unchanged)",
    "parity_space_dim": "dimension of the parity space at order s",
    "selection": "rule that chose the parity vectors among the parity space",
    "attempts": "number of parity-vector choices tried",
    "q": "pole q of the Jordan-form observer",
    "c_of_q": "characteristic polynomial of A at q, c(q) (Thm 6.10)",
}

#: name endings with a generic meaning
_SUFFIXES = (
    ("pole_relative_error", "relative error of the achieved generator poles against the requested ones"),
    ("pole_placement_relative_error", "relative error of the achieved generator poles against the requested ones"),
    ("_relative", "relative residual of the design equation it names (≈ 0: the design verifies)"),
    ("_residual", "residual of the design equation it names (≈ 0: the design verifies)"),
    ("_margin", "margin of the condition it names (≥ 0: holds)"),
)


def describe_check(name: str) -> str:
    """A short description of the check ``name``, or "" when none is known."""
    if name in CHECK_DESCRIPTIONS:
        return CHECK_DESCRIPTIONS[name]
    for end, text in _SUFFIXES:
        if name.startswith(end) or name.endswith(end):
            return text
    return ""
