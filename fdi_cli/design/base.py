"""What every design method returns (DESIGN §3).

A :class:`ResidualGenerator` is the *implementation form*: one state-space system from ``[u; y]`` to
``r``, in the plant's time domain (or discrete with ``ts`` for sample-based methods such as parity
space). The internal form (d, f → r) is obtained by composing it with the plant
(:func:`fdi_cli.design.internal.internal_form`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fdi_cli.numerics.statespace import SS


@dataclass
class ResidualGenerator:
    system: SS  # [u; y] -> r
    method: str
    options: dict
    residuals: tuple[str, ...]
    matrices: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def order(self) -> int:
        return self.system.n

    @property
    def domain(self) -> str:
        return "discrete" if self.system.discrete else "continuous"


@dataclass
class DesignResult:
    generator: ResidualGenerator
    checks: dict = field(default_factory=dict)  # verification residuals and existence numbers
    indices: dict = field(default_factory=dict)  # achieved indices (filled by the pipeline)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
