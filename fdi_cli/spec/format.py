"""The spec format, version 1, as one schema tree.

This tree is the single source of truth: :func:`fdi_cli.spec.load_spec` validates against it and
``fdi schema`` prints it as JSON Schema. Semantic checks that need the model (dimensions, channel
names) live in :mod:`fdi_cli.spec.build`.

Limits on sizes that come from the spec: :mod:`fdi_cli.spec.limits`.
"""

from __future__ import annotations

from fdi_cli.spec.limits import (
    MAX_CHANNELS,
    MAX_RUNS,
    MAX_SCENARIOS,
    MAX_STATES,
    MAX_SUBSTEPS,
    MAX_UNCERTAIN_PARAMETERS,
    MAX_VERTICES,
    STATES_LIMIT_NOTE,
)
from fdi_cli.spec.schema import AnyOf, AnyValue, Dict, F, List, Map, Matrix, Name, Num, Str, Vector

SPEC_VERSION = 1


_RUNS_NOTE = f"at most {MAX_RUNS} Monte Carlo runs; for more, run several seeds and pool the results"

_pos = dict(exclusive_minimum=0.0)

TF = Map({
    "num": F(List(List(Vector("polynomial coefficients, descending powers"), min_len=1), min_len=1,
                  doc="num[i][j]: numerator of output i from input j"), required=True),
    "den": F(AnyOf(Vector("one common denominator"),
                   List(List(Vector(), min_len=1), min_len=1),
                   expected="a common denominator (list of numbers) or one per entry (den[i][j])"),
             required=True),
}, doc="transfer matrix: polynomial coefficients in descending powers of s (or z)")

BOUND = Map({
    "l2": F(Num("energy bound ||d||_2 <= l2 over the whole run", **_pos)),
    "peak": F(Num("amplitude bound |d(t)|_inf <= peak", **_pos)),
}, doc="bound of a deterministic unknown input: one of l2, peak", exclusive=[("l2", "peak")])

DISTURBANCE = Map({
    "name": F(Name("channel name"), required=True),
    "description": F(Str()),
    "B": F(Matrix("state input columns (n x k); a flat list is one column")),
    "D": F(Matrix("output feedthrough columns (m x k)")),
    "tf": F(TF),
    "bound": F(BOUND),
    "signal": F(Str("random test signal used in simulation", enum=["random", "sine", "constant"]),
                default="random"),
}, doc="unknown input d (deterministic)", exclusive=[("B", "tf"), ("D", "tf")])

NOISE = Map({
    "process": F(Map({
        "B": F(Matrix("noise input matrix (n x q); identity if omitted")),
        "covariance": F(Matrix("covariance of the sampled noise (q x q)", square=True), required=True),
    })),
    "measurement": F(Map({
        "covariance": F(Matrix("covariance of the measurement noise (m x m)", square=True), required=True),
    })),
}, doc="stochastic inputs: zero-mean white Gaussian sequences at the sampling time ts, held over each sample")

FAULT = Map({
    "name": F(Name("fault name"), required=True),
    "kind": F(Str("fault kind", enum=["actuator", "sensor", "process", "multiplicative"]), required=True),
    "description": F(Str()),
    "input": F(Name("actuator faults: the plant input it adds to")),
    "output": F(Name("sensor faults: the plant output it adds to")),
    "B": F(Matrix("process faults: state column E_f; multiplicative: dB")),
    "D": F(Matrix("process faults: output column F_f; multiplicative: dD")),
    "tf": F(TF),
    "A": F(Matrix("multiplicative: dA (A + theta dA)", square=True)),
    "C": F(Matrix("multiplicative: dC")),
    "range": F(Vector("physically meaningful range of theta [min, max]")),
}, doc="a fault: additive (actuator/sensor/process) or multiplicative (theta scales dA, dB, dC, dD)")

NONLINEAR = Map({
    "parameters": F(Dict(Num())),
    "definitions": F(Dict(Str())),
    "dynamics": F(Dict(Str("expression for the time derivative (or next value) of a state")), required=True),
    "outputs": F(Dict(Str("expression for an output")), required=True),
    "operating_point": F(Map({"x": F(Vector(), required=True), "u": F(Vector(), required=True)})),
    "state_limits": F(Map({"min": F(Vector()), "max": F(Vector())})),
}, doc="nonlinear 'true' plant used for simulation (expressions in states, inputs, parameters, faults)")

PLANT = Map({
    "domain": F(Str("time domain", enum=["continuous", "discrete"]), required=True),
    "ts": F(Num("sampling time [s]: required if discrete; used to discretise otherwise", **_pos)),
    "states": F(List(Name(), unique_names=True, max_len=MAX_STATES, limit_note=STATES_LIMIT_NOTE)),
    "inputs": F(List(Name(), min_len=0, unique_names=True, max_len=MAX_CHANNELS)),
    "outputs": F(List(Name(), unique_names=True, max_len=MAX_CHANNELS)),
    "A": F(Matrix("state matrix (n x n)", square=True)),
    "B": F(Matrix("input matrix (n x k_u)")),
    "C": F(Matrix("output matrix (m x n)")),
    "D": F(Matrix("feedthrough (m x k_u); zeros if omitted")),
    "tf": F(TF),
    "x0": F(Vector("initial state for simulation (deviation coordinates)")),
    "nonlinear": F(NONLINEAR),
}, doc="the nominal linear plant: A, B, C, D or tf", exclusive=[("A", "tf"), ("C", "tf")])

UNCERTAINTY = Map({
    "norm_bounded": F(Map({
        "E": F(Matrix("state channel of Delta (n x i)"), required=True),
        "F": F(Matrix("output channel of Delta (m x i)")),
        "G": F(Matrix("state factor (j x n)")),
        "H": F(Matrix("input factor (j x k_u)")),
        "J": F(Matrix("disturbance factor (j x k_d)")),
        "bound": F(Num("sigma_max(Delta) <= bound (or Delta^T Delta <= bound I with bound_on: DtD)", **_pos),
                   required=True),
        "bound_on": F(Str("what the bound bounds", enum=["sigma_max", "DtD"]), default="sigma_max"),
    }, doc="[dA dB dEd; dC dD dFd] = [E; F] Delta [G H J], sigma_max(Delta) <= bound")),
    "polytopic": F(Map({
        "vertices": F(List(Map({
            "A": F(Matrix(square=True)), "B": F(Matrix()), "C": F(Matrix()), "D": F(Matrix()),
            "Ed": F(Matrix()), "Fd": F(Matrix()),
        }), min_len=2, max_len=MAX_VERTICES), required=True),
    }, doc="the plant lies in the convex hull of the vertices (omitted matrices are nominal)")),
    "stochastic": F(Map({
        "terms": F(List(Map({
            "A": F(Matrix(square=True)), "B": F(Matrix()), "C": F(Matrix()), "D": F(Matrix()),
            "Ed": F(Matrix()), "Fd": F(Matrix()),
            "variance": F(Num("variance of the scalar random parameter", minimum=0.0)),
            "std": F(Num("standard deviation (instead of variance)", minimum=0.0)),
        }, exclusive=[("variance", "std")])), required=True),
    }, doc="A + sum_i p_i A_i with zero-mean white p_i of the given variance (or std)")),
    "parametric": F(Map({
        "parameters": F(List(Map({
            "name": F(Name()), "lower": F(Num(), required=True), "upper": F(Num(), required=True),
            "A": F(Matrix(square=True)), "B": F(Matrix()), "C": F(Matrix()), "D": F(Matrix()),
            "Ed": F(Matrix()), "Fd": F(Matrix()),
        }, doc="per-unit matrices: the plant is nominal + theta * M for theta in [lower, upper]"),
            max_len=MAX_UNCERTAIN_PARAMETERS,
            limit_note=f"the box has 2^p corner plants, at most 2^{MAX_UNCERTAIN_PARAMETERS} = {MAX_VERTICES}; "
                       "bound the remaining parameters as norm-bounded uncertainty"), required=True),
    }, doc="affine parameters with box bounds; expands to the 2^p box corners (a polytope)")),
    "multimodel": F(Map({
        "models": F(List(Map({
            "A": F(Matrix("the model's own state matrix (n_i x n_i; n_i may differ from the plant's n); required "
                          "unless tf is given", square=True)),
            "B": F(Matrix("input matrix in the model's coordinates (default: the plant's when n_i = n)")),
            "C": F(Matrix("output matrix (m x n_i); required unless tf is given")),
            "D": F(Matrix("input feedthrough (default: the plant's)")),
            "Ed": F(Matrix("disturbance entry in the model's coordinates (default: the plant's when n_i = n)")),
            "Fd": F(Matrix("disturbance feedthrough (default: the plant's)")),
            "Ef": F(Matrix("fault entry in the model's coordinates (default: the plant's when n_i = n)")),
            "Ff": F(Matrix("fault feedthrough (default: the plant's)")),
            "tf": F(Map(TF.fields, doc="the model as a transfer matrix instead of A, B, C, D, Ed, Fd, Ef, Ff: m rows "
                        "(the plant's outputs); columns the plant's inputs, then its disturbance channels, then its "
                        "process faults (one each, in the order of faults); the trailing groups may be omitted when "
                        "they do not enter the plant's states. Realised minimally in its own coordinates; actuator "
                        "and sensor faults act as in the plant")),
        }, exclusive=[("A", "tf"), ("B", "tf"), ("C", "tf"), ("D", "tf"), ("Ed", "tf"), ("Fd", "tf"),
                      ("Ef", "tf"), ("Ff", "tf")]),
            doc="one LTI model with the plant's inputs, outputs, disturbances and faults: state space or tf", min_len=2,
            max_len=MAX_VERTICES), required=True),
        "weights": F(List(Num(minimum=0.0), doc="weight of each model in the FAR over the set (normalised)")),
        "nominal": F(Num("index of the model that is the nominal plant", minimum=0, integer=True)),
    }, doc="a finite set of LTI models, each in its own state coordinates (designs with common coordinates "
           "refuse it)")),
}, doc="model uncertainty: at most one of norm_bounded, polytopic, stochastic, parametric, multimodel",
    exclusive=[("norm_bounded", "polytopic", "stochastic", "parametric", "multimodel")])

CONTROLLER = Map({
    "A": F(Matrix(square=True)), "B": F(Matrix()), "C": F(Matrix()), "D": F(Matrix()),
    "tf": F(TF),
    "Bw": F(Matrix("positive feedback only: reference input matrix of the controller state")),
    "Dw": F(Matrix("positive feedback only: reference feedthrough to u (identity if omitted)")),
    "measured": F(List(Name(), unique_names=True, doc="outputs fed back (default: all)")),
    "feedback": F(Str("negative: u = K (w - y_m); positive: u = K y_m + Gamma w", enum=["negative", "positive"]),
                  default="negative"),
}, doc="output-feedback controller (Ding 2008, Sec. 3.6, eq. 3.45). negative: x_c' = A x_c + B (w - y_m), "
       "u = C x_c + D (w - y_m); positive: x_c' = A x_c + B y_m + Bw w, u = C x_c + D y_m + Dw w; "
       "w is the reference (the simulation input)", exclusive=[("A", "tf")])

def _scalings() -> list[str]:
    from fdi_cli.design.scaling import SCALINGS

    return list(SCALINGS)


DESIGN_ENTRY = Map({
    "method": F(Str("design method (see `fdi methods`); best applicable if omitted")),
    "name": F(Name("label for this design in comparisons")),
    "options": F(Dict(AnyValue("method option; see `fdi methods`"))),
    "scaling": F(Str("residual scaling after the design: fault-gain multiplies r by one power of two so that its "
                     "smallest fault gain (DC gain where nonzero, else the peak gain) is about 1; the exported "
                     "generator, the gains and the threshold are those of the scaled residual, and FAR, FDR and "
                     "verdicts are unchanged (exact scaling); none keeps the design's own normalisation "
                     "(also -o scaling=none)", enum=_scalings()), default="fault-gain"),
})

def _threshold_methods() -> list[str]:
    from fdi_cli.evaluation.registry import threshold_names

    return threshold_names()


THRESHOLD = Map({
    "method": F(Str("threshold method (see `fdi methods`): norm = worst-case gain x bound, simulation = "
                    "empirical quantile of fault-free runs", enum=_threshold_methods), default="norm"),
    "options": F(Dict(AnyValue("threshold-method option"))),
    "far": F(Num("target false alarm rate: by default the probability that a fault-free run of the simulation "
                 "duration raises any alarm (far_per: run), for every threshold method that takes a FAR (simulation, "
                 "chi2, kf-glr, parity-glr, markov-adaptive, randomized); for the chi2 family the per-sample level is "
                 "alpha = 1 - (1 - far)^(1/N) over the N evaluated samples, exact for independent samples and "
                 "conservative (measured per-run FAR <= far) for the correlated window statistic", exclusive_minimum=0.0,
                 maximum=0.5)),
    "far_per": F(Str("convention of far: run (default; any alarm in a fault-free run of the simulation duration) or "
                     "sample (the share of evaluated fault-free samples in alarm, the book's test level)",
                     enum=["run", "sample"]), default="run"),
    "runs": F(Num("fault-free runs used to set a simulation threshold", integer=True, minimum=10,
                  maximum=MAX_RUNS, limit_note=_RUNS_NOTE)),
    "margin": F(Num("multiply the computed threshold by this factor", **_pos), default=1.0),
    "floor": F(Num("lower limit of the threshold, in units of J of the residual as exported (after "
                   "design.scaling): the threshold is max(computed, floor)", minimum=0.0)),
})

def _evaluation_functions() -> list[str]:
    from fdi_cli.evaluation.functions import FUNCTIONS

    return list(FUNCTIONS)


EVALUATION = Map({
    "function": F(Str("evaluation function", enum=_evaluation_functions()), default="rms"),
    "window": F(Num("evaluation window [s]", **_pos)),
    "options": F(Dict(AnyValue("evaluation-function option"))),
    "threshold": F(THRESHOLD),
})

REQUIREMENTS = Map({
    "far": F(Num("maximum false alarm rate per run", minimum=0.0, maximum=1.0)),
    "far_on": F(Str("plants the FAR requirement is checked on: the nominal one, those sampled from the declared uncertainty, or both", enum=["nominal", "sampled", "both"]), default="both"),
    "fdr": F(AnyOf(Num(minimum=0.0, maximum=1.0), Dict(Num(minimum=0.0, maximum=1.0)),
                   expected="a rate for every scenario, or a mapping scenario-or-fault: rate")),
    "fdr_on": F(Str("plants the FDR requirement is checked on: the nominal one, the worst of those sampled from the declared uncertainty (the lowest FDR of a sampled plant over its own runs), or both", enum=["nominal", "sampled", "both"]), default="both"),
    "max_delay": F(AnyOf(Num(minimum=0.0), Dict(Num(minimum=0.0)),
                         expected="a mean detection delay [s] for every scenario, or a mapping scenario-or-fault: delay",
                         doc="maximum mean detection delay [s]")),
})

INPUT = Map({
    "kind": F(Str("known input profile", enum=["zero", "step", "sine", "prbs", "table"]), default="zero"),
    "value": F(Vector("step: level per input (or one for all)")),
    "start": F(Num("step: start time [s]", minimum=0.0), default=0.0),
    "amplitude": F(Vector("sine/prbs: amplitude per input")),
    "frequency": F(Num("sine: frequency [Hz]", **_pos)),
    "offset": F(Vector("sine/prbs: offset per input")),
    "period": F(Num("prbs: hold time [s]", **_pos)),
    "time": F(Vector("table: sample times [s]")),
    "values": F(Matrix("table: one row per time, one column per input")),
}, doc="known input u (the reference w in closed loop)")

SCENARIO = Map({
    "name": F(Name(), required=True),
    "fault": F(Name("fault name"), required=True),
    "shape": F(Str(enum=["step", "ramp", "sine", "pulse"]), default="step"),
    "start": F(Num("onset time [s]", minimum=0.0), required=True),
    "magnitude": F(Num("step/sine/pulse amplitude; ramp: final value (with duration)")),
    "slope": F(Num("ramp: slope per second")),
    "frequency": F(Num("sine: frequency [Hz]", **_pos)),
    "duration": F(Num("pulse width / ramp length [s]", **_pos)),
    "description": F(Str()),
})

SIMULATION = Map({
    "duration": F(Num("simulated time [s], for discrete plants too: duration / ts + 1 samples", **_pos), required=True),
    "plant": F(Str("model simulated for the assessment: the linear model, or plant.nonlinear (the design stays "
                   "linear; threshold from the linear model)", enum=["linear", "nonlinear"]), default="linear"),
    "nonlinear": F(Map({
        "generator": F(Str("continuous generators: integrated with the plant, or ZOH-sampled as on-line",
                           enum=["auto", "continuous", "sampled"]), default="auto"),
        "controller": F(Str("controller: integrated with the plant, or ZOH-discretised at ts (digital)",
                            enum=["continuous", "zoh"]), default="continuous"),
        "substeps": F(Num("RK4 substeps per sample (default from the linearised loop's spectral radius)",
                          integer=True, minimum=1, maximum=MAX_SUBSTEPS,
                          limit_note="for a stiffer model lower ts instead")),
    })),
    "input": F(INPUT),
    "runs": F(Num("Monte Carlo runs per scenario", integer=True, minimum=1, maximum=MAX_RUNS, limit_note=_RUNS_NOTE),
              default=200),
    "seed": F(Num(integer=True, minimum=0), default=1),
    "scenarios": F(List(SCENARIO, min_len=0, unique_names=True, max_len=MAX_SCENARIOS,
                        limit_note="split the scenarios over several specs"), default=[]),
})

REPORT = Map({
    "formats": F(List(Str(enum=["html", "md", "json"])), default=["html", "md", "json"]),
})

SPEC = Map({
    "fdi": F(Num("spec format version", integer=True, minimum=1, maximum=SPEC_VERSION), required=True),
    "name": F(Name("spec name (report folder)"), required=True),
    "description": F(Str()),
    "source": F(Str("where the data comes from")),
    "plant": F(PLANT, required=True),
    "disturbances": F(List(DISTURBANCE, min_len=0, unique_names=True, max_len=MAX_CHANNELS), default=[]),
    "noise": F(NOISE),
    "faults": F(List(FAULT, unique_names=True, max_len=MAX_CHANNELS), required=True),
    "uncertainty": F(UNCERTAINTY),
    "controller": F(CONTROLLER),
    "design": F(DESIGN_ENTRY),
    "designs": F(List(DESIGN_ENTRY)),
    "evaluation": F(EVALUATION),
    "requirements": F(REQUIREMENTS),
    "simulation": F(SIMULATION),
    "report": F(REPORT),
}, doc="fdi plant specification", exclusive=[("design", "designs")])


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of the spec format."""
    s = SPEC.json_schema()
    s["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    s["title"] = f"fdi spec, format version {SPEC_VERSION}"
    return s
