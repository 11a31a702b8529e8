"""Residual evaluation functions, thresholds and decision logic (Ding 2008, Ch. 9–11)."""
