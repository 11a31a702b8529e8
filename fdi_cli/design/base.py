"""What every design method returns.

A :class:`ResidualGenerator` is the *implementation form*: one state-space system from ``[u; y]`` to
``r``, in the plant's time domain (or discrete with ``ts`` for sample-based methods such as parity
space). The internal form (d, f → r) is obtained by composing it with the plant
(:func:`fdi_cli.model.internal.internal_form`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdi_cli.numerics.statespace import SS


@dataclass
class ResidualGenerator:
    """The implementation form [u; y] → r.

    A *bank* of residual generators (isolation schemes, Ding 2008, Ch. 13) is one system whose
    outputs are split into ``groups`` (indices into ``residuals``); ``signatures`` maps each fault to
    the tuple of 0/1 expected per group (1 = the group fires for that fault). ``estimates`` maps
    a fault name to the residual index that estimates it (identification filters, Ch. 14).
    """

    system: SS  # [u; y] -> r
    method: str
    options: dict
    residuals: tuple[str, ...]
    matrices: dict[str, np.ndarray] = field(default_factory=dict)
    groups: tuple[tuple[int, ...], ...] | None = None
    signatures: dict[str, tuple[int, ...]] | None = None
    estimates: dict[str, int] | None = None
    #: T (n_g × n) of an observer-form generator: z − T x does not depend on the plant state (Luenberger
    #: conditions; :mod:`fdi_cli.model.internal` realises R_f of the order n_g with it); None when unknown
    state_map: np.ndarray | None = None

    @property
    def order(self) -> int:
        return self.system.n

    @property
    def domain(self) -> str:
        return "discrete" if self.system.discrete else "continuous"

    def bank_layout(self) -> list[dict] | None:
        """A bank's groups (Ding 2008, Sec. 13.1.2): for each residual group, the rows of the stacked
        generator that form it, their names, and the faults the group is sensitive / insensitive to
        (from ``signatures``, measured on the composition with the plant). None for a single residual
        generator without groups.

        Returns
        -------
        list of dict or None
            ``{"group", "rows", "residuals", "sensitive", "insensitive"}`` per group, rows 0-based.
        """
        if not self.groups:
            return None
        sig = self.signatures or {}
        return [{"group": k + 1, "rows": list(rows), "residuals": [self.residuals[i] for i in rows],
                 "sensitive": [f for f, s in sig.items() if s[k]],
                 "insensitive": [f for f, s in sig.items() if not s[k]]} for k, rows in enumerate(self.groups)]


@dataclass
class DesignResult:
    generator: ResidualGenerator
    checks: dict = field(default_factory=dict)  # verification residuals and existence numbers
    indices: dict = field(default_factory=dict)  # achieved indices (filled by the pipeline)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
