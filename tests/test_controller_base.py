"""controllers._base.ControllerBase through controllers.Passive."""


import numpy as np
import pytest

from acsr import Scenario, simulate
from acsr.protocols import ControllerInfo
from controllers import Passive
from tests._toy import ToyPlant


def test_passive_is_the_offset_torque():
    c = Passive()
    c.reset(ControllerInfo(sample_rate_hz=2000.0, offset_torque_nm=-0.7))
    np.testing.assert_array_equal(c.step(0.0, 0.0, 125.0, np.zeros(1)), [-0.7])
    r = simulate(ToyPlant(), Passive(), Scenario(duration_s=0.05, offset_torque_nm=-0.7))
    np.testing.assert_array_equal(r["command"], -0.7)
    with pytest.raises(ValueError, match="ControllerInfo"):
        c.reset({"sample_rate_hz": 2000.0})
