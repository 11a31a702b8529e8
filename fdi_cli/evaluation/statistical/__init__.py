"""Statistical residual evaluation (Ding 2008, Ch. 10–11): χ² and GLR tests, stochastic and randomized thresholds."""
