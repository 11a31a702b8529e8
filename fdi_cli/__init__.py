"""fdi — a command-line design workbench for model-based fault detection, isolation and
identification, after S.X. Ding, *Model-based Fault Diagnosis Techniques* (Springer 2008)."""

__version__ = "0.1.0"
