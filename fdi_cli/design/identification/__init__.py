"""Ch. 14 of Ding 2008: fault identification filters (perfect, with derivatives, optimal and weighted, fault size)."""
