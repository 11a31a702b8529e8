"""Error types of fdi and the exit codes they map to (docs/contract.rst).

* :class:`SpecError`  — invalid spec or usage: exit 2, message names the YAML path.
* :class:`MethodNotApplicable` — the design method does not apply to this plant: exit 3.
* :class:`NumericsError` — a solver failed or a result did not verify: exit 3.
* :class:`TimeLimitError` — a solve was cut, or not begun, by the wall-clock safety cap ``time_limit``: exit 3.
* :class:`UsageError` — a command-line problem outside the spec (e.g. an output path): exit 2.
* :class:`ExpressionError` — an expression of a nonlinear plant model that is not allowed: exit 2.
* :class:`PoleError` — poles given for an injection or a realisation that cannot be used: exit 3.

Library code raises these. A ``ValueError`` left in the library marks a programming error (an argument of the
Python API that the spec schema or the caller rules out) and says so in a comment; ``except Exception`` only at a
stated boundary (a third-party library that raises any type, a batch worker). ``tests/test_errors_lint.py``
checks both.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_REQUIREMENT = 1
EXIT_SPEC = 2
EXIT_NUMERICS = 3


class FdiError(Exception):
    """Base class: every fdi error carries the exit code the command line returns."""

    exit_code = EXIT_NUMERICS


class SpecError(FdiError):
    """An invalid specification: ``path`` is the YAML path (``plant.A[1][2]``), ``line`` 1-based.

    A usage error on the command line has the option as its path (``-o poles``, ``--method``) and no
    file: its message is ``-o poles: <what was expected>``.
    """

    exit_code = EXIT_SPEC

    def __init__(self, path: str, message: str, line: int | None = None, file: str | None = None):
        self.path = path
        self.message = message
        self.line = line
        self.file = file
        super().__init__(str(self))

    def __str__(self) -> str:
        if self.file is None and self.path.startswith("-"):
            return f"{self.path}: {self.message}"
        where = self.file or "spec"
        if self.line is not None:
            where += f":{self.line}"
        return f"{where}: {self.path or '<root>'}: {self.message}"


class MethodNotApplicable(FdiError):
    """The chosen design method cannot be applied: names the failed condition and alternatives."""

    exit_code = EXIT_NUMERICS

    def __init__(self, method: str, condition: str, alternatives: list[str] | None = None):
        self.method = method
        self.condition = condition
        self.alternatives = alternatives or []
        msg = f"method '{method}' does not apply: {condition}"
        if self.alternatives:
            msg += f" (methods that apply: {', '.join(self.alternatives)})"
        super().__init__(msg)


class NumericsError(FdiError):
    """A numerical computation failed or its result did not pass verification."""

    exit_code = EXIT_NUMERICS


class TimeLimitError(NumericsError):
    """An LMI solve was cut by the wall-clock safety cap (option ``time_limit``), or not begun because it was
    predicted to end past it; the message names the LMI and its size."""


class UsageError(FdiError):
    """A command-line usage problem that is not in a spec (an output path fdi may not write): exit 2."""

    exit_code = EXIT_SPEC


class ExpressionError(FdiError, ValueError):
    """An expression of the nonlinear plant model that does not parse, uses what is not allowed (a name, a
    call outside the whitelist) or exceeds its limits: exit 2. Also a ``ValueError``, as before it joined the
    hierarchy. ``source`` is set by :class:`fdi_cli.model.expressions.ExpressionSystem`:
    ``("definitions", name)`` or ``("targets", key)``."""

    exit_code = EXIT_SPEC
    source: tuple | None = None


class PoleError(NumericsError, ValueError):
    """Poles that cannot be used for an output injection or a realisation (Ding 2008, Secs. 5.2, 6.3): the wrong
    number for the order, repeated, complex without their conjugate, or giving an unstable generator: exit 3.
    Also a ``ValueError``, the type scipy's pole placement raises for the same conditions, so that the design
    method that passed the poles reports both as not applicable in one handler."""
