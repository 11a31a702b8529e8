"""Validation of method options, with YAML paths (``design.options.poles``)."""

from __future__ import annotations

from fdi_cli.spec.schema import Context, Map


def validate_options(schema: Map, options: dict, path: str, ctx: Context | None) -> dict:
    ctx = ctx or Context()
    key = tuple(int(p) if p.isdigit() else p for p in path.split(".")) + ("options",)
    return schema.validate(options or {}, key, ctx)
