"""fdi_cli.design.common.decoupled_columns: the existence test of the PUIDP (Thm 6.2) and option decouple."""

import numpy as np
import pytest
from conftest import random_plant

from fdi_cli.design.common import decoupled_columns, decoupling_exists
from fdi_cli.errors import MethodNotApplicable


def test_columns_of_the_named_disturbances_after_the_existence_test():
    plant = random_plant(np.random.default_rng(3), n=3, m=4, kd=2, kf=1)
    assert decoupling_exists(plant) is None  # m = 4 > k_d = 2: decouplable for a generic plant
    assert decoupled_columns(plant, {}, "uido", ["fdf"]) == [0, 1]
    assert decoupled_columns(plant, {"decouple": ["d2"]}, "uido", ["fdf"]) == [1]
    with pytest.raises(MethodNotApplicable, match="d9"):
        decoupled_columns(plant, {"decouple": ["d9"]}, "uido", ["fdf"])


def test_refused_with_the_failed_condition_and_the_alternatives():
    plant = random_plant(np.random.default_rng(4), n=3, m=2, kd=0, kf=1)
    with pytest.raises(MethodNotApplicable, match=r"k_d = 0") as exc:
        decoupled_columns(plant, {}, "uio", ["fdf", "kalman"])
    assert exc.value.alternatives == ["fdf", "kalman"]
