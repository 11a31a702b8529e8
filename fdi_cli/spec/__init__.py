"""YAML specs → validated :class:`Spec` objects (the format: docs/spec.rst); JSON Schema export."""

from __future__ import annotations

from pathlib import Path

from fdi_cli.errors import SpecError
from fdi_cli.spec.build import Controller, DesignChoice, Spec, build_spec

__all__ = ["Controller", "DesignChoice", "Spec", "load_spec", "resolve_spec_path", "benchmark_names", "names_a_spec"]

BENCHMARK_DIR = Path(__file__).resolve().parent.parent / "benchmarks"


def benchmark_names() -> list[str]:
    return sorted(p.stem for p in BENCHMARK_DIR.glob("*.yaml"))


def names_a_spec(arg: str) -> bool:
    """Whether ``arg`` reads as a spec: an existing file, a YAML path or a bundled benchmark name.

    Parameters
    ----------
    arg : str

    Returns
    -------
    bool
    """
    p = Path(arg)
    return p.exists() or p.suffix in (".yaml", ".yml") or arg in benchmark_names()


def resolve_spec_path(arg: str) -> Path:
    """A path as given, or a bare benchmark name (``three_tank``) → the bundled spec."""
    p = Path(arg)
    try:
        exists = p.exists()
    except OSError:  # a name the file system refuses (too long): reading it reports the error (exit 2)
        return p
    if exists or p.suffix in (".yaml", ".yml") or "/" in arg:
        return p
    bundled = BENCHMARK_DIR / f"{arg}.yaml"
    if bundled.exists():
        return _shown(bundled.resolve())  # the real file, not the package's link to it
    raise SpecError("", f"no such file, and not a bundled benchmark (benchmarks: {', '.join(benchmark_names())})",
                    file=arg)


def _shown(path: Path) -> Path:
    """``path`` relative to the working folder when it is inside it (as a user would type it), else absolute."""
    try:
        return path.relative_to(Path.cwd())
    except ValueError:
        return path


def load_spec(arg: str | Path) -> Spec:
    """Read, validate and build a spec; raise :class:`SpecError` (exit 2) on any defect."""
    from fdi_cli.spec.schema import Context
    from fdi_cli.spec.yamlio import read_spec_file

    path = resolve_spec_path(str(arg))
    data, lines = read_spec_file(path)
    spec = spec_from_data(data, Context(file=str(arg), lines=lines))
    spec.file = str(path)
    return spec


def spec_from_data(data, ctx) -> Spec:
    """Validate and build a spec from its parsed YAML ``data`` (``ctx``: a :class:`~fdi_cli.spec.schema.Context`
    naming the source); raise :class:`SpecError` (exit 2) on any defect."""
    from fdi_cli.spec.format import SPEC

    if not isinstance(data, dict):
        raise ctx.error((), "expected a mapping at the top level with keys fdi, name, plant, faults, ...")
    return build_spec(SPEC.validate(data, (), ctx), ctx)
