"""Plant models: named channel groups, discretisation, closed loop, expression models."""
