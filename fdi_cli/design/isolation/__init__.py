"""Ch. 13 of Ding 2008: fault isolation (residual-generator banks, isolation filters, parity and frequency-domain schemes)."""
