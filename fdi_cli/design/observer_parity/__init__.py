"""Ch. 5 of Ding 2008: fault detection filter, diagnostic observers, parity space and their observer forms."""
