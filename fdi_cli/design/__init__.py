"""Residual-generator design methods, one module per family, behind a registry."""
