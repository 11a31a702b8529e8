"""Ch. 7 of Ding 2008: optimal and approximate decoupling (Kalman, parity optimisation, H2, H∞/H−, unified solution)."""
