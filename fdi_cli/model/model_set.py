"""A model of a ``multimodel`` set given as a transfer matrix (``tf: {num, den}``) or as a python-control
``TransferFunction`` / ``StateSpace``: its columns in the plant's signal partition, realised in the model's own
state coordinates (Ding 2008, Sec. 3.1, (3.1)–(3.4); model sets, Sec. 8.1).

The columns are, in order, the plant's known inputs u, its disturbance channels d and its process faults (one
column each, in the order of ``faults``); trailing groups may be omitted. Actuator faults act through the model's
own input columns and sensor faults add to the outputs, as in the plant. An omitted group is the plant's static
feedthrough when it does not enter the plant's states (E_d = 0, the process fault's E_f column = 0), else
refused: never silently zero.
"""

from __future__ import annotations

import numpy as np

from fdi_cli.errors import SpecError


def _groups(plant) -> list[tuple[str, int, str]]:
    """(group, columns, names) of the signal partition: inputs u, disturbance channels d, process faults."""
    process = [f.name for f in plant.additive_faults if f.kind == "process"]
    return [("inputs", plant.ku, ", ".join(plant.inputs) or "none"),
            ("disturbance channels", plant.kd, ", ".join(plant.disturbance_channels) or "none"),
            ("process faults", len(process), ", ".join(process) or "none")]


def _expected(plant) -> str:
    """What the columns of a model must be, for an error message."""
    counts = sorted({plant.ku, plant.ku + plant.kd, plant.ku + plant.kd + _groups(plant)[2][1]})
    parts = "; then ".join(f"{k} {what} ({names})" for what, k, names in _groups(plant))
    return (f"{' or '.join(map(str, counts))} columns: the plant's {parts} (trailing groups may be omitted when they "
            "do not enter the plant's states)")


def partitioned(A, B, C, D, plant, path: str) -> dict:
    """The eight matrices of a model from its realisation x' = A x + B w, y = C x + D w whose inputs w are the
    plant's signal partition (see the module docstring).

    Parameters
    ----------
    A, B, C, D : array_like
        The model in its own coordinates (n_i states); B and D have the partition's columns.
    plant : Plant
        The plant whose inputs, outputs, disturbances and faults the model has.
    path : str
        YAML path of the model (``uncertainty.multimodel.models[3]``).

    Returns
    -------
    dict
        A, B, C, D, Ed, Fd, Ef, Ff of the model.

    Raises
    ------
    SpecError
        Wrong output or column counts, or an omitted group that enters the plant's states (exit 2).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n, m, ku, kd = A.shape[0], plant.m, plant.ku, plant.kd
    if C.shape[0] != m:
        raise SpecError(path, f"expected {m} outputs (the plant's {', '.join(plant.outputs)}), got {C.shape[0]}")
    kp = _groups(plant)[2][1]
    cols = B.shape[1] if n else D.shape[1]
    if cols not in (ku, ku + kd, ku + kd + kp):
        raise SpecError(path, f"expected {_expected(plant)}; got {cols}")
    B, D = B.reshape(n, cols), D.reshape(m, cols)
    out = {"A": A.reshape(n, n), "B": B[:, :ku], "C": C.reshape(m, n), "D": D[:, :ku]}
    if cols >= ku + kd:
        out["Ed"], out["Fd"] = B[:, ku:ku + kd], D[:, ku:ku + kd]
    elif np.any(plant.Ed):
        raise SpecError(path, f"missing the columns of the disturbance channels ({_groups(plant)[1][2]}): they "
                              f"enter the plant's states (E_d ≠ 0); expected {_expected(plant)}")
    else:
        out["Ed"], out["Fd"] = np.zeros((n, kd)), np.array(plant.Fd, float)
    Ef, Ff = np.zeros((n, plant.kf)), np.array(plant.Ff, float)
    process = 0
    for f in plant.additive_faults:
        c = f.column
        if f.kind == "actuator":
            j = plant.inputs.index(f.target)
            Ef[:, c], Ff[:, c] = out["B"][:, j], out["D"][:, j]
        elif f.kind == "process":
            if cols == ku + kd + kp:
                Ef[:, c], Ff[:, c] = B[:, ku + kd + process], D[:, ku + kd + process]
            elif np.any(plant.Ef[:, c]):
                raise SpecError(path, f"missing the column of process fault {f.name}: it enters the plant's "
                                      f"states (E_f ≠ 0); expected {_expected(plant)}")
            process += 1
    return {**out, "Ef": Ef, "Ff": Ff}


def _control_system(sys, plant, path: str) -> dict:
    """A python-control ``TransferFunction`` (as its ``tf``) or ``StateSpace`` (its matrices) in the partition."""
    dt = sys.dt or 0
    if bool(dt) != bool(plant.discrete) or (plant.discrete and dt is not True and abs(dt - plant.ts) > 1e-12 * plant.ts):
        raise SpecError(path, f"the system's dt = {sys.dt} does not match the plant ("
                              f"{f'discrete, ts = {plant.ts:g}' if plant.discrete else 'continuous, dt = 0'})")
    if hasattr(sys, "num"):
        return model_from_tf({"num": sys.num, "den": sys.den}, plant, path)
    return partitioned(sys.A, sys.B, sys.C, sys.D, plant, path)


def model_from_tf(tf: dict, plant, path: str) -> dict:
    """A model given as a transfer matrix ``{num, den}`` (columns: the plant's signal partition), realised
    minimally (:func:`fdi_cli.model.transfer.realise`, as the plant's own ``tf``) in its own coordinates.

    Parameters
    ----------
    tf : dict
        ``num[i][j]`` and ``den`` (common, or ``den[i][j]``), descending powers of s (z for a discrete plant).
    plant : Plant
        The plant whose signal partition the columns follow.
    path : str
        YAML path of the model.

    Returns
    -------
    dict
        A, B, C, D, Ed, Fd, Ef, Ff of the minimal realisation.

    Raises
    ------
    SpecError
        A defective transfer matrix (at ``path.tf``) or wrong output / column counts (at ``path``) (exit 2).
    """
    from fdi_cli.model.transfer import realise, tf_entries

    num, den, cols = tf_entries(tf, f"{path}.tf")
    if len(num) != plant.m:
        raise SpecError(f"{path}.tf.num", f"expected {plant.m} rows (the plant's outputs "
                                          f"{', '.join(plant.outputs)}), got {len(num)}")
    kp = _groups(plant)[2][1]
    if cols not in (plant.ku, plant.ku + plant.kd, plant.ku + plant.kd + kp):
        raise SpecError(f"{path}.tf.num", f"expected {_expected(plant)}; got {cols}")
    A, Bs, C, Ds = realise([(num, den)], plant.ts if plant.discrete else None, f"{path}.tf")
    return partitioned(A, Bs[0], C, Ds[0], plant, path)


def model_from(mo, plant, path: str) -> dict | None:
    """The matrices of a model given as ``{tf: ...}`` or as a python-control system, or None for a model given by
    its state-space matrices (checked by the caller)."""
    if hasattr(mo, "dt") and (hasattr(mo, "num") or hasattr(mo, "A")):
        return _control_system(mo, plant, path)
    if isinstance(mo, dict) and mo.get("tf") is not None:
        given = [k for k in ("A", "B", "C", "D", "Ed", "Fd", "Ef", "Ff") if mo.get(k) is not None]
        if given:
            raise SpecError(f"{path}.{given[0]}", "give the model either as tf or by its matrices, not both")
        return model_from_tf(mo["tf"], plant, path)
    return None


__all__ = ["model_from", "model_from_tf", "partitioned"]
