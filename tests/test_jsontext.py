"""fdi_cli.jsontext.dumps writes the same text as json.dumps(indent=2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fdi_cli.jsontext import dumps

CASES = [
    {}, [], 0, 1.5, "x", None, True,
    {"a": [], "b": {}, "c": [1, 2.5, -3e-17, 1e300, 7], "d": [[1.0, 2.0], [3.0, 4.0]], "e": [True, 1, None, "s"]},
    {"ü": "ünïcode \"quoted\" \n", 1: "int key", 2.5: "float key", None: "none key", False: "bool key"},
    [[[]], [{}], [1, [2, [3.0, {"k": [float("nan"), 0.1]}]]]],
    (1, 2, (3, 4)),
    {"m": np.random.default_rng(0).standard_normal((20, 30)).tolist(), "i": list(range(50))},
]


@pytest.mark.parametrize("obj", CASES)
def test_same_text_as_json(obj):
    assert dumps(obj) == json.dumps(obj, indent=2)


def test_allow_nan_false_refuses_like_json():
    for bad in ([1.0, math.inf], {"x": math.nan}):
        with pytest.raises(ValueError):
            json.dumps(bad, indent=2, allow_nan=False)
        with pytest.raises(ValueError):
            dumps(bad, allow_nan=False)


def test_unsupported_key_is_a_type_error():
    with pytest.raises(TypeError):
        dumps({(1, 2): 0})
