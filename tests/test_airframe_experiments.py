"""The airframe experiments' quick runs: summary keys (issue 13 contract) and physics."""

from __future__ import annotations

import json
import math

import numpy as np
from numpy.testing import assert_allclose

from experiments import airframe_passive, two_mass_strut


def _summary(tmp_path, module):
    assert module.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    name = module.__name__.rsplit(".", 1)[-1]
    return json.loads((tmp_path / name / "summary.json").read_text())


def test_two_mass_strut_quick(tmp_path):
    s = _summary(tmp_path, two_mass_strut)
    for key in ("null_frequency_hz_undamped", "antiresonance_hz", "relative_difference",
                "null_frequency_hz", "single_strut_minimum_hz", "mass_ratio_sweep"):
        assert key in s
    # undamped: the fuselage null is the single strut's anti-resonance (eq 4.13), any masses
    assert abs(s["relative_difference"]) < 0.01
    assert s["undamped_max_relative_difference"] < 0.01
    assert_allclose(s["antiresonance_hz"], s["antiresonance_hz_eq_4_13"], rtol=1e-6)
    # damped: the two minima part, the fuselage null above the strut minimum
    assert s["null_frequency_hz"] > 1.2 * s["single_strut_minimum_hz"]
    z = s["zero_dof_zeta_0_3"]
    assert_allclose(z["single_strut_minimum_hz"], z["single_strut_minimum_theory_hz"], rtol=1e-4)
    heavy = z["by_mass_scale"][-1]
    assert_allclose(heavy["relative_difference"], z["heavy_mass_limit_relative_difference"],
                    atol=0.01)
    sweep = s["mass_ratio_sweep"]
    assert len(sweep) >= 4 and all(r["null_frequency_hz"] > s["single_strut_minimum_hz"]
                                   for r in sweep)


def test_airframe_passive_quick(tmp_path):
    s = _summary(tmp_path, airframe_passive)
    f = np.array(s["frequencies_hz"])
    assert f.min() == 14.0 and f.max() == 22.0 and np.any(np.isclose(f, 18.0))
    rms = s["rms_acceleration_g"]
    assert set(rms) >= {"rigid", "passive_eha", "ideal_isolator"}
    i = int(np.argmin(np.abs(f - 18.0)))
    assert_allclose(rms["rigid"][i], 0.12, rtol=1e-9)  # hub loads scaled to 0.12 g
    db = s["passive_isolation_db_at_bpf"]
    assert_allclose(db, 20 * math.log10(rms["rigid"][i] / rms["passive_eha"][i]), rtol=1e-12)
    assert db > 0.0 and s["ideal_isolation_db_at_bpf"] > db
    for check in s["time_domain_check"].values():
        assert abs(check["relative_difference"]) < 1e-6
    # the least-squares torques minimise the acceleration sum: never worse than nulling the
    # strut forces, and within the Heavy motor's ratings at this vibration level
    bound = s["control_bound"]
    for speed in ("speed_1", "speed_0.9", "speed_0.8"):
        for o in (1, 2, 3):
            row = bound[speed][f"order_{o}"]
            assert row["reduction_db"] >= row["strut_force_nulling_reduction_db"] - 1e-9
            assert row["reduction_db"] > 0
        assert bound[speed]["rms_torque_nm"] < bound["limits"]["rms_torque_nm"]


def test_airframe_experiments_take_a_device_preset(tmp_path):
    """``--params FILE.toml`` (an EHAParams preset) puts that device in the four struts
    of ``aw101_scale()``: the passive isolation is the one of the airframe built with it,
    not the default Heavy's, and the summary records the file."""
    import pytest

    from acsr.params import EHAParams, save_toml
    from plants import GearboxAirframe

    dev = EHAParams.from_rotorcraft_size("Heavy", notch_hz=17.0)
    path = save_toml(dev, tmp_path / "notch17.toml")
    assert airframe_passive.main(["--quick", "--out", str(tmp_path / "p"), "--no-progress",
                                  "--params", str(path)]) == 0
    s = json.loads((tmp_path / "p" / "airframe_passive" / "summary.json").read_text())
    assert s["provenance"]["params_file"] == str(path)
    af = GearboxAirframe.aw101_scale("linear", eha=dev)
    assert af.eha == dev

    def isolation_db(plant):
        hub, f = plant.hub_loads_aw101((1,))[0], np.array([18.0])
        rigid = airframe_passive.vertical_rms_g(plant.with_actuators("rigid"), f, hub)
        return float(20 * np.log10(rigid / airframe_passive.vertical_rms_g(plant, f, hub))[0])

    assert_allclose(s["passive_isolation_db_at_bpf"], isolation_db(af), rtol=1e-12)
    # a different device, a different isolation (the default Heavy's 4.3 dB)
    assert abs(isolation_db(af) - isolation_db(GearboxAirframe.aw101_scale("linear"))) > 0.5
    with pytest.raises(ValueError, match="EHAParams"):
        GearboxAirframe.aw101_scale(eha="Heavy")
    with pytest.raises(ValueError, match="pump"):
        GearboxAirframe.aw101_scale(eha=dev, pump=2)


def test_two_mass_strut_takes_a_device_and_masses(tmp_path):
    """``--params`` (a LinearEHAParams device) and the quarter masses: the undamped null
    is that device's anti-resonance (the 1 % claim holds for any device), the masses are
    recorded as given."""
    from acsr.params import LinearEHAParams, save_toml

    path = save_toml(LinearEHAParams.table_6_1(), tmp_path / "t61.toml")
    assert two_mass_strut.main(["--quick", "--out", str(tmp_path), "--no-progress",
                                "--params", str(path), "--gearbox-mass", "80",
                                "--fuselage-mass", "900"]) == 0
    s = json.loads((tmp_path / "two_mass_strut" / "summary.json").read_text())
    dev, _ = two_mass_strut.devices(LinearEHAParams.table_6_1())
    anti = two_mass_strut._undamped(dev).passive_min_frequency_hz()
    assert_allclose(s["antiresonance_hz_eq_4_13"], anti, rtol=1e-12)
    assert abs(s["null_frequency_hz_undamped"] / anti - 1.0) < 1e-6
    assert abs(anti - 22.667) > 1.0  # not Table 4.1's device
    assert (s["masses"]["gearbox_mass_kg"], s["masses"]["fuselage_mass_kg"]) == (80.0, 900.0)
