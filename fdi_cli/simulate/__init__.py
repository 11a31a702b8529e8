"""Signal generation, fault injection, vectorised LTI simulation and Monte Carlo assessment."""
