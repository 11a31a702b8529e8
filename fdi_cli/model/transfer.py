"""Transfer matrices given as polynomial coefficients (``tf: {num, den}``, descending powers of s or z) and their
joint minimal realisation in state space (Ding 2008, Sec. 3.1: the transfer matrices of (3.1)–(3.2) and their
state-space realisation (3.3)–(3.4)).

Used for the plant's ``tf`` form with the transfer functions of its disturbances and process faults, and for the
models of a ``multimodel`` uncertainty given as transfer matrices. Every defect raises
:class:`~fdi_cli.errors.SpecError` at the YAML path it was given.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import SpecError
from fdi_cli.spec.limits import MAX_STATES, STATES_LIMIT_NOTE


def _common(den) -> bool:
    """Whether ``den`` is one common denominator (a list of numbers) rather than one per entry (den[i][j])."""
    if isinstance(den, np.ndarray):
        return den.ndim == 1
    return all(np.isscalar(x) for x in den)


def tf_entries(tf: dict, path: str, rows: int | None = None) -> tuple[list, list, int]:
    """The entries of one transfer matrix ``{num, den}``, checked.

    Parameters
    ----------
    tf : dict
        ``num[i][j]`` (coefficients of output i from input j) and ``den``: one common denominator or ``den[i][j]``.
    path : str
        YAML path of the ``tf`` mapping (``plant.tf``, ``uncertainty.multimodel.models[2].tf``).
    rows : int, optional
        The expected number of rows (outputs), when known.

    Returns
    -------
    (list, list, int)
        Numerators and denominators as ``[i][j]`` lists of coefficient arrays, and the number of columns.

    Raises
    ------
    SpecError
        Rows of different lengths, the wrong number of rows, a denominator list of the wrong shape, a zero
        denominator, a denominator of degree above the state limit, or an improper entry (exit 2).
    """
    num = [[np.asarray(x, float).ravel() for x in row] for row in tf["num"]]
    widths = {len(r) for r in num}
    if len(widths) != 1:
        raise SpecError(f"{path}.num", "rows have different lengths; expected num[i][j] for every output i, input j")
    cols = widths.pop()
    if rows is not None and len(num) != rows:
        raise SpecError(f"{path}.num", f"expected {rows} rows (outputs), got {len(num)}")
    den = tf["den"]
    if _common(den):
        common = np.asarray(den, float).ravel()
        dens = [[common for _ in range(cols)] for _ in num]
    else:
        dens = [[np.asarray(x, float).ravel() for x in row] for row in den]
        if len(dens) != len(num) or any(len(r) != cols for r in dens):
            raise SpecError(f"{path}.den", f"expected a common denominator or {len(num)}x{cols} denominators")
    for i, (nrow, drow) in enumerate(zip(num, dens)):
        for j, (nn, dd) in enumerate(zip(nrow, drow)):
            if not np.any(dd != 0):
                raise SpecError(f"{path}.den", "a denominator is zero")
            dn = np.trim_zeros(dd, "f")
            if dn.size - 1 > MAX_STATES:
                raise SpecError(f"{path}.den", f"a denominator of degree {dn.size - 1}; {STATES_LIMIT_NOTE}")
            if np.trim_zeros(nn, "f").size > dn.size:
                raise SpecError(f"{path}.num[{i}][{j}]",
                                "improper transfer function (numerator degree > denominator degree)")
    return num, dens, cols


def realise(blocks: list[tuple[list, list]], ts: float | None, path: str) -> tuple[np.ndarray, list, np.ndarray, list]:
    """Joint minimal realisation of the transfer matrix [G_1, G_2, …] whose column blocks share the outputs.

    Parameters
    ----------
    blocks : list of (num, den)
        Column blocks as returned by :func:`tf_entries` (the same number of rows each).
    ts : float or None
        Sampling time of a discrete-time transfer matrix (powers of z); None or 0 for continuous time.
    path : str
        YAML path that a failure of the realisation is reported at.

    Returns
    -------
    (A, [B_1, B_2, …], C, [D_1, D_2, …])
        One state vector x' = A x + Σ B_k u_k, y = C x + Σ D_k u_k (``control.minreal`` of ``control.ss``).

    Raises
    ------
    SpecError
        The transfer matrix cannot be realised (exit 2).
    """
    rows = len(blocks[0][0])
    full_num = [[list(x) for num, _ in blocks for x in num[i]] for i in range(rows)]
    full_den = [[list(x) for _, den in blocks for x in den[i]] for i in range(rows)]
    import control

    try:
        sys = control.minreal(control.ss(control.tf(full_num, full_den, ts or 0)), verbose=False)
    except Exception as exc:  # boundary: python-control raises a zoo of types; reported as a SpecError
        raise SpecError(path, f"cannot realise the transfer matrix: {exc}") from None
    A, Ball, C, Dall = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    Bs, Ds, col = [], [], 0
    for num, _ in blocks:
        w = len(num[0]) if num else 0
        Bs.append(Ball[:, col:col + w])
        Ds.append(Dall[:, col:col + w])
        col += w
    return A, Bs, C, Ds


__all__ = ["realise", "tf_entries"]
