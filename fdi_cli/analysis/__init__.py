"""Structural analysis (Ding 2008, Ch. 4, Ch. 6, Sec. 13.1): detectability, isolability,
identifiability, decoupling existence, achievable fault signatures. Entry point: :func:`check_plant`."""


def check_plant(plant, frequencies=None, **kw):
    from fdi_cli.analysis.check import check_plant as _c

    return _c(plant, frequencies, **kw)


def format_check_table(result):
    from fdi_cli.analysis.check import format_check_table as _f

    return _f(result)


__all__ = ["check_plant", "format_check_table"]
