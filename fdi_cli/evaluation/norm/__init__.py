"""Norm-based residual evaluation (Ding 2008, Ch. 9): nominal and LMI threshold gains, threshold generators."""
