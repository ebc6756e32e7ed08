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
from plants import PlantDivergedError, ResonantEHA, simulate_batch
from plants import _eha_kernel as K
from plants import _eha_lanes as LANES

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
    """Nineteen varied plants (one full lane block plus three lanes refilled from the
    queue, padding lanes in the parallel split): every output and final state
    bit-identical."""
    plants = _varied(LANES.NL + 3)
    outs = _check_equal(plants, Scenario(duration_s=0.1), backends=("auto", "lanes",
                                                                    "lanes_serial"))
    assert np.ptp(outs[:, -1, 0]) > 1.0  # the plants do differ (F_net at the end, N)


def test_lanes_equal_scalar_voltage_mode_and_commands():
    """Voltage mode (winding current integrated) with a different, varying command per
    plant and per sample, and a 25 V supply so that the drive's voltage clip binds."""
    plants = [p.with_options(params=replace(p.params, motor=replace(p.params.motor,
                                                                     supply_voltage=25.0)))
              for p in _varied(3, motor_mode="voltage")]
    sc = Scenario(duration_s=0.06)
    rng = np.random.default_rng(5)
    cmds = -1.0 + 0.4 * rng.standard_normal((3, sc.n_samples(FS)))
    outs = _check_equal(plants, sc, cmds, backends=("lanes",))
    volts = np.abs(outs[:, :, K.OUTPUT_NAMES.index("voltage")])
    assert np.isclose(volts.max(), 25.0, rtol=1e-12)  # clipped at the supply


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
    bookkeeping, DOP853); asking for ``lanes`` explicitly names the reason."""
    sc = Scenario(duration_s=0.005)
    for plants, why in (([ResonantEHA.table_4_2()], "refeeding"),
                        ([ResonantEHA.proof_of_concept(energy=True)], "energy"),
                        ([ResonantEHA.proof_of_concept(method="dop853")], "8\\(5,3\\)")):
        _, out_auto = simulate_batch(plants, sc, FS)
        _, out_numba = simulate_batch(plants, sc, FS, backend="numba")
        assert_array_equal(out_auto, out_numba)
        with pytest.raises(ValueError, match=why):
            simulate_batch(plants, sc, FS, backend="lanes")
    mixed = [ResonantEHA.proof_of_concept(), ResonantEHA.proof_of_concept(motor_mode="voltage")]
    assert "motor mode" in LANES.lanes_supported(np.stack([p.parameter_vector for p in mixed]),
                                                 np.array([10]))


def _kernel_inputs(plants, sc):
    """The arrays simulate_batch hands to the batch kernels."""
    n = sc.n_samples(FS)
    dt = 1.0 / FS
    t = np.arange(n) * dt
    phase0 = np.ascontiguousarray(sc.phase(t), dtype=float)
    omega = np.ascontiguousarray(sc.interval_rates(t, dt), dtype=float)
    drive = tuple(np.ascontiguousarray(np.asarray(v, dtype=float))
                  for v in (sc.orders, sc.amplitudes, sc.phases))
    y0 = np.stack([p.reset(sc) for p in plants])
    params = np.stack([p.parameter_vector for p in plants])
    scale = np.stack([p.error_scale for p in plants])
    bound = np.stack([p.divergence_bound for p in plants])
    cmds = np.full((len(plants), n), sc.offset_torque_nm)
    return dt, phase0, omega, drive, y0, params, scale, bound, cmds


def test_lanes_failures_mid_run_and_refill_like_the_scalar_kernel():
    """Two of nineteen plants exceed a (tightened) divergence bound mid-run: each stops
    with the scalar kernel's status, failing sample and state, its lane takes the next
    plant, and every other plant's outputs and final state stay bit-identical. Run on two
    lane blocks (padding), on one (refill), and on two sharing lanes in 3-sample
    segments."""
    m_pl = LANES.NL + 3
    plants = _varied(m_pl)
    sc = Scenario(duration_s=0.05)
    dt, phase0, omega, drive, y0, params, scale, bound, cmds = _kernel_inputs(plants, sc)
    n = cmds.shape[1]
    # the motor angle swings up to ~1 rad within the first ~30 samples
    late = LANES.NL + 1
    bound[1, K.S_THM] = 0.7  # plant 1 (first block) fails part-way ...
    bound[late, K.S_THM] = 0.9  # ... and a refill later
    ref = [y0.copy(), np.zeros((m_pl, n, K.N_OUT)), np.zeros((m_pl, 2), dtype=np.int64)]
    K.batch_kernel_serial(ref[0], 0.0, dt, cmds, phase0, omega, *drive, params, plants[0].rtol,
                          scale, bound, plants[0].max_steps, ref[1], ref[2])
    assert (list(ref[2][[1, late], 0]) == [2, 2] and 0 < ref[2][1, 1] < n
            and 0 < ref[2][late, 1] < n)
    assert np.all(np.delete(ref[2][:, 0], [1, late]) == 0)
    taylor, _ = LANES.drive_taylor_table(dt, phase0, omega, *drive)
    for groups, seg in ((2, LANES.SEGMENT_SAMPLES), (1, LANES.SEGMENT_SAMPLES), (2, 3)):
        got = [y0.copy(), np.zeros((m_pl, n, K.N_OUT)), np.zeros((m_pl, 2), dtype=np.int64)]
        LANES.lanes_batch_kernel(got[0], np.zeros(m_pl, dtype=np.int64), 0.0, dt, cmds, taylor,
                                 params, plants[0].rtol, scale, bound, plants[0].max_steps,
                                 got[1], got[2], groups, seg)
        assert_array_equal(got[2], ref[2])
        assert_array_equal(got[0], ref[0])
        for m in range(m_pl):
            k = ref[2][m, 1]  # outputs exist for the samples completed before a failure
            assert_array_equal(got[1][m, :k], ref[1][m, :k])


def test_lanes_shared_in_segments_keep_the_bits():
    """Plants that yield their lane every few samples and resume in another lane, in
    another order, still give the scalar kernel's results bit for bit (each sample
    interval starts from the state and its carried step size alone): more plants than
    lanes in each of two blocks and in one, 7-sample segments, the default, and whole
    plants."""
    m_pl = 2 * LANES.NL + 5
    plants = _varied(m_pl, seed=5)
    sc = Scenario(duration_s=0.04)
    dt, phase0, omega, drive, y0, params, scale, bound, cmds = _kernel_inputs(plants, sc)
    n = cmds.shape[1]
    ref_states, ref_outs = _scalar(plants, sc, cmds)
    taylor, _ = LANES.drive_taylor_table(dt, phase0, omega, *drive)
    for seg in (7, LANES.SEGMENT_SAMPLES, 0):
        for groups in (2, 1):
            y, out = y0.copy(), np.zeros((m_pl, n, K.N_OUT))
            status = np.full((m_pl, 2), -1, dtype=np.int64)
            LANES.lanes_batch_kernel(y, np.zeros(m_pl, dtype=np.int64), 0.0, dt, cmds, taylor,
                                     params, plants[0].rtol, scale, bound, plants[0].max_steps,
                                     out, status, groups, seg)
            assert_array_equal(status, np.c_[np.zeros(m_pl, int), np.full(m_pl, n)])
            assert_array_equal(out, ref_outs, err_msg=f"seg {seg}, {groups} blocks")
            assert_array_equal(y, ref_states, err_msg=f"seg {seg}, {groups} blocks")


def test_pick_gives_a_free_lane_the_most_remaining_work():
    """_pick: plants not started first (batch order), then the ready plant with the most
    samples left times its own trials per sample; never one in a lane or finished."""
    pk = np.array([10, 0, 40, 20, 0, 30])
    spent = np.array([100.0, 0.0, 800.0, 300.0, 0.0, 90.0])
    st = np.array([0, 1, 0, 0, 0, 0])  # plant 1 is in a lane
    assert LANES._pick(pk, spent, st, 100) == 4  # the one ready plant not started
    st[4] = 1
    # remaining work: (100 - pk) * spent / pk = 900, -, 1200, 1200, -, 210: the first of
    # the two largest
    assert LANES._pick(pk, spent, st, 100) == 2
    st[2] = 2
    assert LANES._pick(pk, spent, st, 100) == 3
    st[:] = [1, 2, 1, 2, 1, 2]
    assert LANES._pick(pk, spent, st, 100) == -1


def test_lanes_report_a_failure_like_the_scalar_kernel():
    """Plants that run out of steps stop the batch with the scalar kernel's error (same
    time, reason and state)."""
    plants = _varied(9)
    for p in plants:
        p.max_steps = 3  # a batch shares one limit
    sc = Scenario(duration_s=0.01)
    with pytest.raises(PlantDivergedError) as scalar_err:
        simulate_batch(plants, sc, FS, backend="numba")
    with pytest.raises(PlantDivergedError) as lane_err:
        simulate_batch(plants, sc, FS, backend="lanes")
    assert lane_err.value.time == scalar_err.value.time
    assert lane_err.value.reason == scalar_err.value.reason
    assert_array_equal(lane_err.value.state, scalar_err.value.state)
    plants[4].max_steps = 4
    with pytest.raises(ValueError, match="max_steps"):
        simulate_batch(plants, sc, FS)


@pytest.mark.parametrize("frequency_hz", [8.0, 20.0, 30.0, 60.0])
def test_drive_bucket_covers_every_interval_and_keeps_the_bits(frequency_hz):
    """The lanes evaluate the drive polynomials from the smallest degree bucket at or above
    every interval's degree: no nonzero coefficient lies above it, no smaller bucket would
    do, and a batch at that bucket still equals the scalar kernel bit for bit."""
    sc = Scenario(frequency_hz=frequency_hz, duration_s=0.02)
    n = sc.n_samples(FS)
    dt = 1.0 / FS
    t = np.arange(n) * dt
    taylor, low = LANES.drive_taylor_table(
        dt, sc.phase(t), sc.interval_rates(t, dt), *(np.asarray(v, dtype=float)
                                                    for v in (sc.orders, sc.amplitudes,
                                                              sc.phases)))
    assert low >= 0
    d = LANES._drive_bucket(taylor)
    assert d in LANES.D_BUCKETS
    assert not np.any(taylor[:, 0, d + 1:]) and not np.any(taylor[:, 1, d:])
    top = max(j for j in range(taylor.shape[2]) if np.any(taylor[:, :, j]))
    assert d == min(b for b in LANES.D_BUCKETS if b >= top)
    _check_equal(_varied(9), sc, backends=("lanes_serial",))


def test_lane_error_norm_kinds_follow_norm_kind():
    """The lane loop writes the error-norm kind of its integrated states out with the
    layout's angle constants (``_rhs_block``); it must be ``norm_kind``'s rule for every
    state it integrates, in torque (7 states) and voltage mode (8), enclosed circuit."""
    import inspect

    NORM_ABS, NORM_OFF, NORM_REL = K.NORM_ABS, K.NORM_OFF, K.NORM_REL
    src = inspect.getsource(LANES._rhs_block.py_func)
    assert "kind = NORM_ABS if (j == S_THM or j == S_THP) else NORM_REL" in src
    for volt, n in ((False, 7), (True, 8)):
        for j in range(n):
            lane = NORM_ABS if j in (K.S_THM, K.S_THP) else NORM_REL
            assert K.norm_kind(j, volt, False) == lane != NORM_OFF
