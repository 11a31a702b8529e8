"""Limits on sizes that come from the spec, in one low-layer module so that every stage can check
them (each refused with a message naming the YAML path and the limit; the reading limits are in :mod:`fdi_cli.spec.yamlio`, the number and expression limits in
:mod:`fdi_cli.spec.schema` and :mod:`fdi_cli.model.expressions`):

* :data:`MAX_STATES` states (n, also after realising transfer functions);
* :data:`MAX_CHANNELS` inputs, outputs, disturbance channels, noise channels or faults (each);
* :data:`MAX_UNCERTAIN_PARAMETERS` parameters of a parametric box (it has 2^p corner plants) and
  :data:`MAX_VERTICES` polytope vertices;
* :data:`MAX_SCENARIOS` simulation scenarios;
* :data:`MAX_RUNS` Monte Carlo runs (simulation and simulation threshold), :data:`MAX_SUBSTEPS` RK4
  substeps per sample, :data:`MAX_SAMPLES` samples per run;
* :data:`MAX_SIMULATION_BYTES`: the estimated memory of the Monte Carlo arrays (runs x samples x
  signal channels x 8 bytes, :func:`fdi_cli.spec.build.simulation_bytes`), checked when the spec is
  built.
"""

from __future__ import annotations

MAX_STATES = 500  #: states n: the design numerics cost O(n^3) and more (the LMI methods O(n^6))
#: what to do about a model above :data:`MAX_STATES`
STATES_LIMIT_NOTE = f"fdi designs for at most {MAX_STATES} states; reduce the model (e.g. balanced truncation)"
MAX_CHANNELS = 200  #: inputs, outputs, disturbance or noise channels, faults (each)
MAX_UNCERTAIN_PARAMETERS = 12  #: parameters of a parametric box: 2^12 = 4096 corner plants
MAX_VERTICES = 2 ** MAX_UNCERTAIN_PARAMETERS  #: vertices of a polytope
MAX_SCENARIOS = 100  #: simulation scenarios
MAX_RUNS = 100_000  #: Monte Carlo runs
MAX_SUBSTEPS = 10_000  #: RK4 substeps per sample of the nonlinear simulation
MAX_SAMPLES = 5_000_000  #: samples per simulated run (duration / ts)
MAX_SIMULATION_BYTES = 4 * 1024 ** 3  #: estimated memory of the Monte Carlo arrays (4 GiB)
