"""Normal ranks asked several times of one check, computed once.

The structural tests of one `fdi check` ask the normal rank of the same channel more than once: a single additive
fault's G_fi for its detectability (Thm 4.1) and for its identifiability (Def. 4.9), the stacked [G_f1 … G_fl] of
the isolability cross-check (Thm 4.2) and of the identifiability of all faults. :func:`shared_normal_rank` answers
a repeated question (the same realisation, tolerance, points and seed) with the first answer, so the verdict and its
deciding numbers are those of :func:`fdi_cli.numerics.zeros.normal_rank` on that realisation, bit for bit.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from fdi_cli.numerics.defaults import resolve
from fdi_cli.numerics.zeros import NormalRank, normal_rank

#: answers kept (a check of l faults asks about 3·l + 4 distinct channels)
MEMO_SIZE = 64


def _key(arrays: tuple, rtol: float, points: int, seed: int) -> tuple:
    """The question as a hashable value: shapes and exact bytes of the arrays (as statespace.shared_freqresp)."""
    return tuple((M.shape, M.tobytes()) for M in arrays), rtol, points, seed


@lru_cache(maxsize=MEMO_SIZE)
def _answer(key: tuple) -> NormalRank:
    blobs, rtol, points, seed = key
    arrays = tuple(np.frombuffer(b, dtype=float).reshape(shape) for shape, b in blobs)
    return normal_rank(arrays, rtol=rtol, points=points, seed=seed)


def shared_normal_rank(A, B, C, D, rtol: float | None = None, points: int = 5, seed: int = 0) -> NormalRank:
    """:func:`~fdi_cli.numerics.zeros.normal_rank` of (A, B, C, D), remembered for identical arguments.

    Parameters
    ----------
    A, B, C, D : array_like
        Realisation of G(p) = C(pI − A)⁻¹B + D (Ding 2008, Sec. 4.1).
    rtol : float, optional
        Relative rank tolerance (default ``defaults["rank_rtol"]``).
    points, seed : int
        Random evaluation points and their seed.

    Returns
    -------
    NormalRank
        The answer of ``normal_rank`` (shared between callers: read it, do not change its arrays).

    Raises
    ------
    NumericsError
        As ``normal_rank`` (disagreeing Rosenbrock and direct ranks); a failure is not remembered.
    """
    rt = float(resolve("rank_rtol", rtol))
    arrays = tuple(np.ascontiguousarray(M, dtype=float) for M in (A, B, C, D))
    return _answer(_key(arrays, rt, int(points), int(seed)))


__all__ = ["shared_normal_rank"]
