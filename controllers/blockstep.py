"""Block stepping of the revolution-rate harmonic controllers (HHC, QPAllocator).

Between two revolution updates an engaged HHC commands a fixed synthesis: ``offset +
sum_k Re{u_k e^{i k phi}}`` with ``u`` and ``offset`` held, so the commands of the
samples up to the next revolution are known before the plant runs, and the per-sample
work left is the estimation (the Kalman step of :mod:`controllers.kalman`, the
revolution sums) and the bad-sample screen. :class:`HarmonicBlockStepper` does exactly
that work of :meth:`controllers._harmonic.HarmonicControllerBase.step` in two compiled
calls per block, so that a loop (``acsr.simulate``) can advance the plant a block at a
time and call Python once per revolution:

* :meth:`HarmonicBlockStepper.plan` -- from the tachometer phases and speeds of the
  coming samples: how many of them are regular (speed plausible, no tachometer phase
  jump, no revolution completed: the sample that completes one is left to ``step``, which
  runs the update) and their commands (the synthesis and its clip, as ``_command``);
* :meth:`HarmonicBlockStepper.consume` -- the measurements of those samples, in order,
  with the state updates ``step`` makes (screen: the phase and speed kept for the jump
  test, the passive-start excursions; the revolution clock; the revolution sums; the
  estimator step and its revolution sum; the clip count), stopping before the first
  sample ``step`` would treat otherwise (non-finite or implausible measurement), which
  the loop then gives to ``step``.

The arithmetic is the per-sample path's, operation for operation, so a block-stepped run
equals the per-sample one bit for bit (``tests/test_block_loop.py``,
``tests/test_airframe_block_loop.py``). It applies only in the state and configuration
where that path is the one described (:meth:`ready`): engaged, no fallback, no
bad-sample run pending, the compiled Kalman update, the multi-actuator HHC's internal
command model and time-domain failure test only as their own classes (their per-sample
calls, ``CommandResponseModel.output`` / ``hold`` and ``ModelFailureDetector.sample`` /
``hold``, are made for each consumed sample in step's order; the estimator is given the
measurement minus the model's response), the phasor failure test only beside a command
model (it then acts at the revolution update alone), and the class's own ``step`` /
``_screen`` / ``_observe`` / ``_adapt`` / ``_command`` (a subclass that overrides one of
them is stepped per sample). Anything else -- faults, fallback, re-identification --
runs through ``step`` as before.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from controllers._harmonic import TWO_PI, HarmonicControllerBase, PhaseClock, _synthesise_into
from controllers._mimo import CommandResponseModel, ModelFailureDetector
from controllers.kalman import KalmanHarmonicEstimator, _kalman_step

__all__ = ["HarmonicBlockStepper"]

# slots of the scalar state vector shared by plan and consume
_LAST_PHASE, _HAS_LAST_PHASE, _LAST_SPEED, _CLOCK_LAST, _HAS_CLOCK_LAST, _REVS, \
    _COMPLETED, _COUNT, _NSTEPS, _ZCOUNT, _N_SLOTS = range(11)


@njit(cache=True, error_model="numpy", inline="always")
def clipped_command(out, offset, u, phase, orders, limit):
    """``step``'s command for one sample into ``out`` [N m]: the synthesis (offset plus
    harmonics at tachometer ``phase``), clipped to +-``limit``; returns 0 (within the
    limit), 1 (clipped) or -1 (non-finite: ``step`` enters the fallback). Both compiled
    steppers' one definition of it."""
    if _synthesise_into(out, offset, u, phase, orders, limit):
        return 0
    return clip_to_limit(out, limit)


@njit(cache=True, error_model="numpy", inline="always")
def clip_to_limit(out, limit):
    """A synthesised command ``out`` [N m] that is not within +-``limit``: -1 if any
    entry is non-finite (``step`` enters the fallback), else each entry clipped to
    +-``limit`` in place and 1 (the command was clipped)."""
    for a in range(out.shape[0]):
        if not math.isfinite(out[a]):
            return -1
    for a in range(out.shape[0]):
        if out[a] > limit:
            out[a] = limit
        elif out[a] < -limit:
            out[a] = -limit
    return 1


@njit(cache=True, error_model="numpy", inline="always")
def screen_sample(meas, j, phase, speed, S, lo, hi, fs, jump_lim, start_thr, has_mean,
                  last_mean, y_ref, y_ref_seen, sums, sums2, take_revolution):
    """``step``'s screen, revolution clock and revolution sums for sample ``j`` of
    ``meas`` (tachometer ``phase`` [rad], ``speed`` [rad/s]): every test first, and only
    for a sample that passes (speed plausible, no phase jump, finite and plausible
    measurement; with ``take_revolution`` False also no revolution completed) the state
    changes -- the screen's kept phase, speed and passive-start excursions, the clock
    (with the completed count in ``S[_COMPLETED]``), the sums and the sample count in the
    slots ``S``. Returns 0 for a sample ``step`` treats otherwise (nothing changed), 1
    for a regular one, 2 for one that completes a revolution (committed as ``step``
    commits it before its revolution update; only with ``take_revolution``). The one
    definition of that per-sample path for both compiled steppers (this module's
    consume through :func:`regular_sample`, :mod:`controllers.fxlms_block`); the slots
    are this module's first ``_NSTEPS + 1``."""
    ns = meas.shape[1]
    w = abs(speed) if math.isfinite(speed) else math.nan
    if not (lo <= w <= hi) or not math.isfinite(phase):
        return 0
    has_last = S[_HAS_LAST_PHASE] > 0.5
    if has_last:
        expect = S[_LAST_PHASE] + S[_LAST_SPEED] / fs
        jump = (phase - expect + math.pi) % TWO_PI - math.pi
        if abs(jump) > jump_lim:
            return 0
    tot = 0.0
    for i in range(ns):
        tot += meas[j, i]
    if not math.isfinite(tot):
        return 0
    passive_start = S[_REVS] < start_thr
    if has_mean and not passive_start:
        for i in range(ns):
            if abs(meas[j, i] - last_mean[i]) > y_ref[i]:
                return 0
    # --- clock
    code = 1
    if S[_HAS_CLOCK_LAST] > 0.5:
        d = (phase - S[_CLOCK_LAST] + math.pi) % TWO_PI - math.pi
        rv = S[_REVS] + d / TWO_PI
        nrev = math.floor(rv + 1e-12)
        if nrev > S[_COMPLETED]:
            if not take_revolution:
                return 0
            S[_COMPLETED] = nrev
            code = 2
    else:
        rv = S[_REVS]
    # --- commit: screen state, clock, revolution sums
    if has_mean and passive_start:
        for i in range(ns):
            dev = abs(meas[j, i] - last_mean[i])
            if dev > y_ref_seen[i]:
                y_ref_seen[i] = dev
    S[_LAST_PHASE] = phase
    S[_HAS_LAST_PHASE] = 1.0
    S[_LAST_SPEED] = w
    S[_CLOCK_LAST] = phase
    S[_HAS_CLOCK_LAST] = 1.0
    S[_REVS] = rv
    for i in range(ns):
        v = meas[j, i]
        sums[i] += v
        sums2[i] += v * v
    S[_COUNT] += 1.0
    return code


@njit(cache=True, error_model="numpy", inline="always")
def regular_sample(meas, j, phase, speed, S, lo, hi, fs, jump_lim, start_thr, has_mean,
                   last_mean, y_ref, y_ref_seen, sums, sums2):
    """:func:`screen_sample` of a sample that must not complete a revolution: True for
    a regular sample (committed), False otherwise (nothing changed)."""
    return screen_sample(meas, j, phase, speed, S, lo, hi, fs, jump_lim, start_thr,
                         has_mean, last_mean, y_ref, y_ref_seen, sums, sums2, False) == 1


@njit(cache=True, error_model="numpy")
def _plan_kernel(phases, speeds, S, lo, hi, fs, jump_lim, offset, u, orders, limit, cmds,
                 clipped):
    """Regular samples from the start of ``phases``: returns their number ``nb``; fills
    ``cmds[:nb]`` [N m] and ``clipped[:nb]`` (the command exceeded the limit and was
    clipped). ``S`` (the state slots) is read, not changed."""
    last_phase = S[_LAST_PHASE]
    has_last = S[_HAS_LAST_PHASE] > 0.5
    last_speed = S[_LAST_SPEED]
    clock_last = S[_CLOCK_LAST]
    has_clock = S[_HAS_CLOCK_LAST] > 0.5
    revs = S[_REVS]
    completed = S[_COMPLETED]
    na = offset.shape[0]
    out = np.empty(na)
    for j in range(phases.shape[0]):
        phase = phases[j]
        speed = speeds[j]
        w = abs(speed) if math.isfinite(speed) else math.nan
        if not (lo <= w <= hi) or not math.isfinite(phase):
            return j
        if has_last:
            expect = last_phase + last_speed / fs
            jump = (phase - expect + math.pi) % TWO_PI - math.pi
            if abs(jump) > jump_lim:
                return j
        if has_clock:
            d = (phase - clock_last + math.pi) % TWO_PI - math.pi
            r = revs + d / TWO_PI
            if math.floor(r + 1e-12) > completed:
                return j  # this sample completes a revolution: step() runs the update
            revs = r
        clock_last = phase
        has_clock = True
        last_phase = phase
        has_last = True
        last_speed = w
        code = clipped_command(out, offset, u, phase, orders, limit)
        if code < 0:
            return j  # step() enters the fallback
        clipped[j] = code == 1
        for a in range(na):
            cmds[j, a] = out[a]
    return phases.shape[0]


@njit(cache=True, error_model="numpy")
def _consume_kernel(phases, speeds, meas, obs, S, lo, hi, fs, jump_lim, start_thr, has_mean,
                    last_mean, y_ref, y_ref_seen, sums, sums2, x, P, x_prior, row, ph, orders,
                    i0, q, r, xsum, revs_out):
    """The state updates of ``step`` for the regular samples ``meas`` (rows in order);
    returns how many were consumed (it stops before a sample that is not regular).
    ``obs``: what the estimator is given for each sample (``meas`` itself, or the
    measurement minus the command model's response); ``revs_out[j]``: the clock's
    revolutions after sample ``j``."""
    for j in range(meas.shape[0]):
        if not regular_sample(meas, j, phases[j], speeds[j], S, lo, hi, fs, jump_lim,
                              start_thr, has_mean, last_mean, y_ref, y_ref_seen, sums,
                              sums2):
            return j
        revs_out[j] = S[_REVS]
        phase = phases[j]
        # --- _observe: the estimator step and its revolution sum
        n_steps = S[_NSTEPS] + 1.0
        S[_NSTEPS] = n_steps
        _kalman_step(x, P, x_prior, row, ph, obs[j], phase, orders, i0, q, r,
                     int(n_steps) % 64 == 0)
        for i in range(x.shape[0]):
            xsum[i] += x[i]
        S[_ZCOUNT] += 1.0
    return meas.shape[0]


def _same(obj: Any, name: str, owner: type) -> bool:
    return getattr(type(obj), name, None) is getattr(owner, name)


def load_slots(c: Any, S: np.ndarray) -> None:
    """The controller ``c``'s per-sample state that :func:`regular_sample` reads and
    writes, into the slots ``S`` (the screen's kept phase and speed, the clock, the
    sample count, the estimator's step count)."""
    S[_HAS_LAST_PHASE] = c._last_phase is not None
    S[_LAST_PHASE] = c._last_phase if c._last_phase is not None else 0.0
    S[_LAST_SPEED] = c._last_speed
    clk = c.clock
    S[_HAS_CLOCK_LAST] = clk._last is not None
    S[_CLOCK_LAST] = clk._last if clk._last is not None else 0.0
    S[_REVS] = clk.revolutions
    S[_COMPLETED] = clk.completed
    S[_COUNT] = c._count
    S[_NSTEPS] = c.estimator._n_steps


def store_slots(c: Any, S: np.ndarray, t_last: float, clip_count: int, x: np.ndarray,
                P: np.ndarray) -> None:
    """Back into ``c`` after committed samples (the last at ``t_last`` [s]): the slots
    of :func:`load_slots`, the clip count and the Kalman filter's state ``x``, ``P`` (as
    ``step`` leaves them: prior and posterior the same after the update)."""
    est = c.estimator
    c.t = t_last
    c._last_phase = float(S[_LAST_PHASE])
    c._last_speed = float(S[_LAST_SPEED])
    c.clock._last = float(S[_CLOCK_LAST])
    c.clock.revolutions = float(S[_REVS])
    c._count = int(S[_COUNT])
    est._n_steps = int(S[_NSTEPS])
    c.clip_count = int(clip_count)
    kf = est.kf
    kf.x_prior = est._x_prior
    kf.P_prior = P
    kf.x_post = x
    kf.P_post = P


class HarmonicBlockStepper:
    """Block-stepping companion of an HHC or QPAllocator (see the module docstring).

    Parameters
    ----------
    controller : HHC | QPAllocator
        The controller, reset (``controller.reset(info)``) before :meth:`plan`.
    """

    def __init__(self, controller: Any) -> None:
        from controllers.hhc import HHC

        if not isinstance(controller, HHC):
            raise ValueError(f"HarmonicBlockStepper: controller must be an HHC or "
                             f"QPAllocator, got {type(controller).__name__}")
        self.c = controller
        self._hhc = HHC
        self._S = np.zeros(_N_SLOTS)
        self._cmds = np.empty((0, 0))
        self._clipped = np.zeros(0, dtype=np.bool_)

    # ---------------------------------------------------------------- eligibility
    def supported(self) -> bool:
        """The controller's configuration allows block stepping at all (its class keeps
        the per-sample methods this module reproduces, one estimator of the compiled
        kind, a command model and failure tests only of the kinds described in the
        module docstring)."""
        c = self.c
        if c.info is None:
            return False
        base, hhc = HarmonicControllerBase, self._hhc
        for name in ("step", "_screen", "_adapt"):
            if not _same(c, name, base):
                return False
        if not (_same(c, "_observe", hhc) and _same(c, "_command", hhc)):
            return False
        est = c.estimator
        cm, mdet = c._cmodel, c._mdet
        # the command model and its time-domain failure test are stepped in consume
        # sample by sample with step's own calls (_model_residuals); the phasor failure
        # test runs at the revolution update only, except without a command model (then
        # step filters the held command per sample: not reproduced here)
        return (type(est) is KalmanHarmonicEstimator and not est.use_filterpy_update
                and type(c.clock) is PhaseClock
                and (cm is None or type(cm) is CommandResponseModel)
                and (mdet is None or (type(mdet) is ModelFailureDetector and cm is not None))
                and (c._detector is None or cm is not None)
                # online T identification filters the command every sample
                and getattr(c, "t_identification", None) is None)

    def ready(self) -> bool:
        """The state is one where ``step``'s regular path applies (engaged, no fallback,
        no bad-sample run or re-identification pending, the estimator's filter of the
        expected shape)."""
        c = self.c
        if c._sup_state != "engaged" or c.fallback or c._bad_run or c._ident is not None:
            return False
        kf = c.estimator.kf
        x, P = kf.x, kf.P
        return (x.ndim == 1 and x.dtype == np.float64 and x.flags.c_contiguous
                and P.dtype == np.float64 and P.flags.c_contiguous
                and c.u.dtype == np.complex128 and c.u.flags.c_contiguous
                and c.offset.dtype == np.float64)

    # ---------------------------------------------------------------- state slots
    def _load(self) -> np.ndarray:
        c, S = self.c, self._S
        load_slots(c, S)
        S[_ZCOUNT] = c._zcount
        return S

    def _limits(self) -> tuple[float, float, float, float]:
        c = self.c
        sup = c.supervisor
        w_nom = 2.0 * math.pi * c.info.nominal_frequency_hz
        return (sup.speed_range[0] * w_nom, sup.speed_range[1] * w_nom, float(c.fs),
                math.radians(sup.phase_jump_deg))

    # ---------------------------------------------------------------- block
    def plan(self, phases: np.ndarray, speeds: np.ndarray) -> tuple[int, np.ndarray]:
        """The regular samples at the start of ``phases`` (the wrapped tachometer phases
        [rad] the controller will read) and ``speeds`` [rad/s]: ``(nb, commands)``,
        ``commands`` shape (nb, n_a) [N m] as ``step`` will return them."""
        c = self.c
        n = phases.shape[0]
        if self._cmds.shape[0] < n or self._cmds.shape[1] != c.n_a:
            self._cmds = np.empty((max(n, 256), c.n_a))
            self._clipped = np.zeros(max(n, 256), dtype=np.bool_)
        lo, hi, fs, jl = self._limits()
        nb = _plan_kernel(phases, speeds, self._load(), lo, hi, fs, jl, c.offset, c.u,
                          c.orders, float(c.info.torque_limit_nm), self._cmds, self._clipped)
        return int(nb), self._cmds[:nb]

    def consume(self, t: np.ndarray, phases: np.ndarray, speeds: np.ndarray,
                meas: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """Process the planned samples' measurements ``meas`` (n, n_s) read at times
        ``t`` [s]; returns ``(nc, revolutions, clip_count)`` -- how many were consumed
        (``nc < n``: sample ``nc`` is for ``step``) and, per consumed sample, the
        clock's revolutions and the clip count after it (for the diagnostics)."""
        c = self.c
        est = c.estimator
        x, P = est._state()
        S = self._load()
        lo, hi, fs, jl = self._limits()
        n = meas.shape[0]
        revs = np.empty(n)
        has_mean = c.last_mean is not None
        last_mean = c.last_mean if has_mean else c._sum
        cm = c._cmodel
        if cm is not None:
            obs, snaps = self._model_residuals(cm, meas)
        else:
            obs = meas
        nc = int(_consume_kernel(phases, speeds, meas, obs, S, lo, hi, fs, jl,
                                 c.start_revolutions + 1.0 - 1e-9, has_mean,
                                 np.asarray(last_mean, dtype=float), c._y_ref, c._y_ref_seen,
                                 c._sum, c._sum2, x, P, est._x_prior, est._row, est._ph,
                                 est.orders, est._i0, est._q, est._r, c._xsum, revs))
        clipped = self._clipped[:nc]
        # (no clip in the block, the common case: the count as it is, without the cumsum)
        clips = (np.full(nc, c.clip_count, dtype=np.int64) if not np.count_nonzero(clipped)
                 else c.clip_count + np.cumsum(clipped, dtype=np.int64))
        if cm is not None:
            cm.x, cm.u_prev = snaps[nc]
            mdet = c._mdet
            if mdet is not None:
                cmds = self._cmds
                mdet.samples(phases[:nc], obs[:nc], cmds[:nc])  # sample, hold per row
        if nc:
            store_slots(c, S, t[nc - 1], clips[-1], x, P)
            c._zcount = int(S[_ZCOUNT])
        return nc, revs[:nc], clips

    def _model_residuals(self, cm: Any, meas: np.ndarray) -> tuple[np.ndarray, list]:
        """What step's ``_observe`` gives the estimator with a command model: each
        planned sample's measurement minus the model's response (``cm.output()``), the
        model then advanced with the planned command (``cm.hold``, as ``_command`` does)
        -- the same calls in the same order, so the same bits. Returns the residuals
        (n, n_s) and the model's ``(x, u_prev)`` before each sample and after the last
        (the loop keeps the state after the samples it consumes)."""
        if type(cm) is CommandResponseModel:  # one compiled call, the same bits
            return cm.residuals(meas, self._cmds[:meas.shape[0]])
        n = meas.shape[0]
        obs = np.empty_like(meas)
        cmds = self._cmds
        snaps = [(cm.x, cm.u_prev)]
        for j in range(n):
            obs[j] = meas[j] - cm.output()
            cm.hold(cmds[j])
            snaps.append((cm.x, cm.u_prev))
        return obs, snaps

    def diagnostics(self, revolutions: float, clip_count: int,
                    base: dict[str, Any] | None = None) -> dict[str, Any]:
        """``controller.diagnostics()`` as it reads after a regular sample whose clock
        and clip count were ``revolutions`` and ``clip_count``: within a block only these
        two change (``base``: the dict of :meth:`controller.diagnostics` at the block's
        end, reused)."""
        out = dict(self.c.diagnostics() if base is None else base)
        out["revolutions"] = float(revolutions)
        out["clip_count"] = int(clip_count)
        return out
