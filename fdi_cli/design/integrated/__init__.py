"""Ch. 12 of Ding 2008: integrated design of residual generator, evaluation, threshold and decision (FAR/FDR)."""
