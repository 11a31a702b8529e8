"""Ch. 6 of Ding 2008: perfect unknown-input decoupling (UIO, UI-FDF, UI parity relations, frequency domain)."""
