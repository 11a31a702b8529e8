"""Fault isolation: decision logic on fault signature tables, Monte Carlo isolation assessment,
and plots (Ding 2008, Ch. 13).

* :mod:`fdi_cli.isolation.decision` — signature tables, hypothesis matching, isolation time;
* :mod:`fdi_cli.isolation.assessment` — confusion matrices and delays from alarm arrays, the
  pipeline hook :func:`~fdi_cli.isolation.assessment.assess_bank`;
* :mod:`fdi_cli.report.isolation_plots` — residual grids, signature heat maps, f̂ vs f, weighting plots.
"""
