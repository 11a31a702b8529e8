"""Decision logic of fault isolation: signature tables and hypothesis matching (Ding 2008,
Sec. 13.1.2 (Table 13.1), eqs. 13.57–13.59 (DOS/GOS logic)).

A *signature table* S has one row per fault and one column per residual (group): S[j, i] = 1 if
residual group i reacts to fault j. Each group is evaluated against its own threshold, which gives
the fired vector b ∈ {0, 1}^G. A *hypothesis* is a set of faults; its expected pattern is the OR of
their rows. With ``max_faults = 1`` (the single-fault assumption of the DOS/GOS and of Table 13.1)
the hypotheses are the single faults; with ``max_faults = k`` every set of at most k faults.

Matching is exact: b is compared with the expected pattern of every hypothesis. The outcome is

* ``no_fault`` — b = 0;
* ``unique``   — exactly one hypothesis matches (the isolated fault set);
* ``ambiguous``— several hypotheses match (e.g. faults with identical rows: the table cannot tell
  them apart, so the logic never names one of them);
* ``none``     — no hypothesis matches (a pattern the table does not explain).

The isolation time of an alarm sequence is the first instant from which the decision on the
latched pattern (a group counts as fired once it has fired since the start) is unique and stays
the same until the end.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

NO_FAULT, UNIQUE, AMBIGUOUS, NONE = "no_fault", "unique", "ambiguous", "none"


@dataclass(frozen=True)
class SignatureTable:
    """Rows = faults, columns = residual groups (Ding 2008, Table 13.1 layout)."""

    faults: tuple[str, ...]
    residuals: tuple[str, ...]
    matrix: np.ndarray  # (k_f, G) of 0/1

    def __post_init__(self):
        M = np.asarray(self.matrix, dtype=int).reshape(len(self.faults), len(self.residuals))
        if np.any((M != 0) & (M != 1)):
            raise ValueError("a signature table holds 0/1 entries only")  # programming error: tables are built by fdi
        object.__setattr__(self, "matrix", M)

    @classmethod
    def from_signatures(cls, signatures: dict, residuals=None) -> SignatureTable:
        """From the ``ResidualGenerator.signatures`` mapping fault → 0/1 tuple per group."""
        faults = tuple(signatures)
        G = len(next(iter(signatures.values()))) if signatures else 0
        names = tuple(residuals) if residuals is not None else tuple(f"r{i + 1}" for i in range(G))
        return cls(faults, names, np.array([signatures[f] for f in faults], dtype=int).reshape(len(faults), G))

    @classmethod
    def from_subsets(cls, faults, sensitive_sets, residuals=None) -> SignatureTable:
        """Table from the fault sets each residual is sensitive to (Example 13.1: S_1 … S_10)."""
        faults = tuple(faults)
        M = np.zeros((len(faults), len(sensitive_sets)), int)
        for i, S in enumerate(sensitive_sets):
            for f in S:
                M[faults.index(f), i] = 1
        names = tuple(residuals) if residuals is not None else tuple(f"r{i + 1}" for i in range(M.shape[1]))
        return cls(faults, names, M)

    def row(self, fault: str) -> tuple[int, ...]:
        return tuple(int(x) for x in self.matrix[self.faults.index(fault)])

    def restricted(self, columns) -> SignatureTable:
        cols = list(columns)
        return SignatureTable(self.faults, tuple(self.residuals[i] for i in cols), self.matrix[:, cols])

    def to_dict(self) -> dict:
        return {"faults": list(self.faults), "residuals": list(self.residuals),
                "matrix": self.matrix.tolist()}


@dataclass(frozen=True)
class Decision:
    status: str  # no_fault | unique | ambiguous | none
    candidates: tuple[tuple[str, ...], ...] = ()  # matching hypotheses (fault sets)
    fired: tuple[int, ...] = ()

    @property
    def isolated(self) -> tuple[str, ...] | None:
        return self.candidates[0] if self.status == UNIQUE else None

    def to_dict(self) -> dict:
        return {"status": self.status, "candidates": [list(c) for c in self.candidates], "fired": list(self.fired)}


@dataclass
class Hypotheses:
    """All fault sets of size 1..max_faults and their expected patterns (OR of rows)."""

    table: SignatureTable
    max_faults: int = 1
    sets: list = field(default_factory=list)
    patterns: np.ndarray | None = None

    def __post_init__(self):
        k = len(self.table.faults)
        M = self.table.matrix.astype(bool)
        sets, pats = [], []
        for size in range(1, min(self.max_faults, k) + 1):
            for c in itertools.combinations(range(k), size):
                sets.append(tuple(self.table.faults[j] for j in c))
                pats.append(np.any(M[list(c)], axis=0))
        self.sets = sets
        self.patterns = np.array(pats, dtype=bool).reshape(len(sets), M.shape[1])

    def match_codes(self, fired: np.ndarray) -> np.ndarray:
        """(..., G) bool → (..., H) bool: which hypotheses explain each pattern exactly."""
        fired = np.asarray(fired, dtype=bool)
        return np.all(fired[..., None, :] == self.patterns, axis=-1)


def match(fired, table: SignatureTable, max_faults: int = 1, hypotheses: Hypotheses | None = None) -> Decision:
    """Match one fired vector b (length G) against the table (Ding 2008, Sec. 13.1.2 decision logic)."""
    b = np.asarray(fired, dtype=bool).reshape(-1)
    if b.size != len(table.residuals):
        raise ValueError(f"fired vector has {b.size} entries, the table has {len(table.residuals)} residual groups")  # programming error (caller)
    fired_t = tuple(int(x) for x in b)
    if not b.any():
        return Decision(NO_FAULT, (), fired_t)
    hyp = hypotheses or Hypotheses(table, max_faults)
    hits = np.flatnonzero(hyp.match_codes(b))
    cands = tuple(hyp.sets[i] for i in hits)
    if len(cands) == 1:
        return Decision(UNIQUE, cands, fired_t)
    if len(cands) > 1:
        return Decision(AMBIGUOUS, cands, fired_t)
    return Decision(NONE, (), fired_t)


def indistinguishable(table: SignatureTable, max_faults: int = 1) -> list[tuple[tuple[str, ...], ...]]:
    """Classes of hypotheses with the same expected pattern (size > 1), and hypotheses with the
    zero pattern (undetectable: they look like 'no fault')."""
    hyp = Hypotheses(table, max_faults)
    classes: dict = {}
    for s, p in zip(hyp.sets, hyp.patterns):
        classes.setdefault(tuple(p.tolist()), []).append(s)
    out = [tuple(v) for k, v in classes.items() if len(v) > 1 or not any(k)]
    return out


def isolable_faults(table: SignatureTable) -> dict[str, bool]:
    """Single-fault isolability from the table: a row that is non-zero and unlike every other row."""
    M = table.matrix
    out = {}
    for j, f in enumerate(table.faults):
        row = M[j]
        others = np.delete(M, j, axis=0)
        out[f] = bool(row.any() and not np.any(np.all(others == row, axis=1)))
    return out


def minimal_distinguishing_columns(table: SignatureTable, max_size: int | None = None) -> list[int] | None:
    """Smallest set of residual groups whose restricted rows are still non-zero and pairwise distinct
    for all faults that are distinguishable with the whole table (single-fault assumption;
    Example 13.1: r_1 … r_5 suffice). Exhaustive for up to 16 groups, greedy otherwise."""
    M = table.matrix
    G = M.shape[1]
    iso = isolable_faults(table)
    keep = [j for j, f in enumerate(table.faults) if iso[f]]

    def ok(cols):
        sub = M[np.ix_(keep, list(cols))]
        if not np.all(sub.any(axis=1)):
            return False
        return len({tuple(r) for r in sub.tolist()}) == len(keep) and all(
            tuple(M[j, list(cols)]) != tuple(M[i, list(cols)]) for j in keep for i in range(M.shape[0]) if i != j)

    if not keep:
        return []
    if G <= 16:
        for size in range(1, (max_size or G) + 1):
            for cols in itertools.combinations(range(G), size):
                if ok(cols):
                    return list(cols)
        return None
    cols = list(range(G))
    for c in range(G - 1, -1, -1):
        trial = [x for x in cols if x != c]
        if trial and ok(trial):
            cols = trial
    return cols


def latched(alarms: np.ndarray) -> np.ndarray:
    """(…, N, G) alarms → fired-since-start patterns (logical OR accumulated along time)."""
    return np.logical_or.accumulate(np.asarray(alarms, dtype=bool), axis=-2)


@dataclass(frozen=True)
class IsolationTrace:
    final: Decision
    isolation_index: int | None  # sample from which the decision is unique and unchanged
    first_alarm_index: int | None


def isolate_sequence(alarms: np.ndarray, table: SignatureTable, max_faults: int = 1, start_index: int = 0,
                     hypotheses: Hypotheses | None = None) -> IsolationTrace:
    """Decision over an alarm sequence of one run, shape (N, G); alarms before ``start_index``
    (e.g. before the fault onset) are ignored."""
    a = np.asarray(alarms, dtype=bool)[start_index:]
    hyp = hypotheses or Hypotheses(table, max_faults)
    return _trace_from_latched(latched(a), hyp, start_index, table)


def _trace_from_latched(L: np.ndarray, hyp: Hypotheses, offset: int, table: SignatureTable) -> IsolationTrace:
    N = L.shape[0]
    if N == 0:
        return IsolationTrace(Decision(NO_FAULT), None, None)
    final = match(L[-1], table, hypotheses=hyp)
    anyf = L.any(axis=1)
    first = int(np.argmax(anyf)) + offset if anyf.any() else None
    if final.status != UNIQUE:
        return IsolationTrace(final, None, first)
    # the pattern only grows; the decision equals the final one from the first sample whose latched
    # pattern equals the final pattern (a unique final pattern has one hypothesis)
    same = np.all(L == L[-1], axis=1)
    k = int(np.argmax(same))
    return IsolationTrace(final, k + offset, first)


def isolate_runs(alarms: np.ndarray, table: SignatureTable, max_faults: int = 1, start_index: int = 0
                 ) -> list[IsolationTrace]:
    """:func:`isolate_sequence` for every run of an alarm array (runs, N, G)."""
    a = np.asarray(alarms, dtype=bool)
    hyp = Hypotheses(table, max_faults)
    L = latched(a[:, start_index:, :])
    return [_trace_from_latched(L[i], hyp, start_index, table) for i in range(a.shape[0])]


def describe(decision: Decision) -> str:
    """The decision in words (report)."""
    if decision.status == NO_FAULT:
        return "no residual fired: fault-free"
    if decision.status == UNIQUE:
        return f"isolated: {', '.join(decision.isolated)}"
    if decision.status == AMBIGUOUS:
        return "ambiguous: " + " or ".join("{" + ", ".join(c) + "}" for c in decision.candidates)
    return f"no match: pattern {''.join(map(str, decision.fired))} is not explained by the signature table"


def logic_in_words(table: SignatureTable, max_faults: int = 1) -> list[str]:
    """One line per hypothesis: 'r1, r3 fire and r2 does not ⇒ f1' (report)."""
    hyp = Hypotheses(table, max_faults)
    lines = []
    for s, p in zip(hyp.sets, hyp.patterns):
        on = [table.residuals[i] for i in np.flatnonzero(p)]
        off = [table.residuals[i] for i in np.flatnonzero(~p)]
        if not on:
            lines.append(f"{', '.join(s)}: no residual reacts (undetectable by this bank)")
            continue
        txt = f"{', '.join(on)} fire" + (f" and {', '.join(off)} do not" if off else "")
        lines.append(f"{txt} ⇒ {' + '.join(s)}")
    return lines


__all__ = ["AMBIGUOUS", "NONE", "NO_FAULT", "UNIQUE", "Decision", "Hypotheses", "IsolationTrace",
           "SignatureTable", "describe", "indistinguishable", "isolable_faults", "isolate_runs",
           "isolate_sequence", "latched", "logic_in_words", "match", "minimal_distinguishing_columns"]
