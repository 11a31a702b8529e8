"""Shared numerical kernels (pure functions on numpy arrays)."""
