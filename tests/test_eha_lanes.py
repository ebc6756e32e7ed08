"""plants._eha_lanes: the SIMD lane kernel gives the scalar kernel's results bit for bit.

Every lane performs the scalar Dormand-Prince loop's operations in the same order, so a
lane batch must equal ``ResonantEHA.advance_many`` run plant by plant exactly (not to a
tolerance): any difference means the two right-hand sides or step controls have drifted.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from acsr.params import EHAParams
from acsr.scenarios import Scenario, SpeedRamp
from plants import ResonantEHA
from plants import _eha_kernel as K
from plants import _eha_lanes as LANES
from plants.eha import PlantDivergedError, simulate_batch

FS = 2000.0


def _varied(n: int, seed: int = 3, **options) -> list[ResonantEHA]:
    """``n`` proof-of-concept plants with bulk moduli and strut stiffnesses drawn at random
    (the benchmark's variation)."""
    rng = np.random.default_rng(seed)
    base = EHAParams.table_5_2()
    return [ResonantEHA(replace(base, strut_stiffness=k,
                                hydraulics=replace(base.hydraulics, bulk_modulus=b)), **options)
            for k, b in zip(rng.uniform(13e6, 16e6, n), rng.uniform(500e6, 900e6, n))]


def _scalar(plants, sc, commands):
    """Each plant on its own through the scalar kernel."""
    n = commands.shape[1]
    dt = 1.0 / FS
    t = np.arange(n) * dt
    states, outs = [], []
    for plant, cmd in zip(plants, commands):
        s, o = plant.advance_many(plant.reset(sc), 0.0, dt, cmd, sc.phase(t),
                                  sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                  sc.phases)
        states.append(s)
        outs.append(o)
    return np.array(states), np.array(outs)


def _check_equal(plants, sc, commands=None, backends=("lanes", "lanes_serial")):
    n = sc.n_samples(FS)
    if commands is None:
        commands = np.full((len(plants), n), sc.offset_torque_nm)
    ref_states, ref_outs = _scalar(plants, sc, commands)
    for backend in backends:
        states, outs = simulate_batch(plants, sc, FS, commands=commands, backend=backend)
        assert_array_equal(outs, ref_outs, err_msg=backend)
        assert_array_equal(states, ref_states, err_msg=backend)
    return ref_outs


def test_lanes_equal_scalar_default_plant_with_refill():
    """Eleven varied plants (one full lane block plus three lanes refilled from the queue,
    padding lanes in the parallel split): every output and final state bit-identical."""
    plants = _varied(11)
    outs = _check_equal(plants, Scenario(duration_s=0.1))
    assert np.ptp(outs[:, -1, 0]) > 1.0  # the plants do differ (F_net at the end, N)


def test_lanes_equal_scalar_voltage_mode_and_commands():
    """Voltage mode (winding current integrated, supply clip) with a different, varying
    command per plant and per sample."""
    plants = _varied(3, motor_mode="voltage")
    sc = Scenario(duration_s=0.06)
    rng = np.random.default_rng(5)
    cmds = -1.0 + 0.4 * rng.standard_normal((3, sc.n_samples(FS)))
    _check_equal(plants, sc, cmds, backends=("lanes",))


def test_lanes_equal_scalar_rigid_shaft_straddled_ramp():
    """Rigid coupling and kink location off (steps straddle the friction kinks), on a
    rotor-speed ramp (drive rate changing from interval to interval)."""
    plants = _varied(3, split_shaft=False, free_play=False)
    sc = Scenario(duration_s=0.06, rotor_speed=SpeedRamp(change=-0.1, start_s=0.01,
                                                          duration_s=0.04))
    _check_equal(plants, sc, backends=("lanes",))
    plants = _varied(2, locate_kinks=False)
    _check_equal(plants, Scenario(duration_s=0.05), backends=("lanes",))


def test_lanes_equal_scalar_through_cavitation():
    """A large stroke drives a chamber onto the cavitation floor, so that the lanes'
    scalar branch of the smooth floor (exp / log1p) is taken."""
    plants = _varied(2)
    sc = Scenario(amplitude_m=1.0e-3, duration_s=0.05)
    outs = _check_equal(plants, sc, backends=("lanes",))
    p_min = outs[:, :, 1:3].min()
    p_floor = plants[0].parameter_vector[K.P_PV]  # absolute vapour pressure [Pa]
    assert p_min < p_floor + 40 * plants[0].cavitation_width  # the floor's smooth band


def test_lanes_fall_back_or_refuse():
    """``auto`` runs what the lanes cannot on the scalar kernel (refeeding circuit, energy
    bookkeeping); asking for ``lanes`` explicitly names the reason."""
    sc = Scenario(duration_s=0.005)
    for plants, why in (([ResonantEHA.table_4_2()], "refeeding"),
                        ([ResonantEHA.proof_of_concept(energy=True)], "energy")):
        _, out_auto = simulate_batch(plants, sc, FS)
        _, out_numba = simulate_batch(plants, sc, FS, backend="numba")
        assert_array_equal(out_auto, out_numba)
        with pytest.raises(ValueError, match=why):
            simulate_batch(plants, sc, FS, backend="lanes")
    mixed = [ResonantEHA.proof_of_concept(), ResonantEHA.proof_of_concept(motor_mode="voltage")]
    assert "motor mode" in LANES.lanes_supported(np.stack([p.parameter_vector for p in mixed]),
                                                 np.array([10]))


def test_lanes_report_a_failure_like_the_scalar_kernel():
    """A plant that runs out of steps stops the batch with the scalar kernel's error (same
    time and state); the other lanes' plants are unaffected."""
    plants = _varied(3)
    for p in plants:
        p.max_steps = 3  # a batch shares plants[0]'s limit
    sc = Scenario(duration_s=0.01)
    with pytest.raises(PlantDivergedError) as scalar_err:
        simulate_batch(plants, sc, FS, backend="numba")
    with pytest.raises(PlantDivergedError) as lane_err:
        simulate_batch(plants, sc, FS, backend="lanes")
    assert lane_err.value.time == scalar_err.value.time
    assert lane_err.value.reason == scalar_err.value.reason
    assert_array_equal(lane_err.value.state, scalar_err.value.state)
