"""Compiled closed loop of FxLMS: the per-sample filtered-x update and the plant's sample
interval in one compiled loop between revolutions.

FxLMS adapts its weights every sample, and the command of sample ``k`` depends on the
measurement of sample ``k`` (the estimator and gradient steps come first), so, unlike HHC
(:mod:`controllers.blockstep`), the commands of a block are not known before the plant
runs: the plant cannot run a block ahead. What can run a block at a time is the loop
itself. :meth:`FxLMSBlockStepper.run` steps, for ``k = k0 ..``, the controller's
per-sample update (:func:`_fxlms_sample`) and then the plant's compiled one-sample
advance (the plant's ``sample_kernel()``, e.g. :meth:`plants.ResonantEHA.sample_kernel`:
the function its ``advance`` calls, and its trailing arguments), in one compiled call
(:mod:`acsr._fxlms_loop`, which imports both kernels: ``plants`` and ``controllers`` do
not import each other):
measurement ``hist[k]`` (+ the scenario's noise), command, plant interval, outputs. At
a sample that completes a revolution it returns after that sample's estimator step, for
the per-revolution work in Python (``HarmonicControllerBase._revolution``: estimates,
watchdog, path updates); the next call resumes that sample with its adaptation step and
command (or, when the revolution update left the regular path, e.g. for the fallback,
``_finish_sample`` does them in Python). It returns before any sample ``step`` would
treat otherwise.

The arithmetic is the per-sample path's operation for operation -- the screen, the
revolution clock and sums, the Kalman step (:func:`controllers.kalman._kalman_step`), the
gradient step (:func:`controllers.fxlms._kalman_gradient_step`), the limit enforcement (the
shaft rule with either branch of ``Supervisor.least_unloaded``, the managed or fixed offset
and their projections: the compiled functions of
:mod:`controllers._harmonic`), the synthesis and clip; and the plant's own one-sample
kernel with ``advance``'s arguments -- so a run equals the per-sample loop's bit for bit
(``tests/test_fxlms_block.py``). It applies where that path is the one described
(:meth:`FxLMSBlockStepper.ready`): engaged, no fallback, no bad-sample run,
``error="kalman"``, no online identification, the secondary-path estimate in use, the
compiled Kalman update, FxLMS's own methods (a subclass overriding one is stepped per
sample), one actuator, and (``acsr.simulate``) no faults or gearbox force. A plant failure
or a non-finite output at sample ``k`` returns with the controller's update of ``k`` done
and the plant state before ``k``; the loop reruns that interval through ``advance`` to
raise its error as the per-sample loop does.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from controllers._harmonic import (
    HarmonicControllerBase,
    PhaseClock,
    _limits_exceeded,
    _managed_offset,
    _project_inplace,
    _scale_managed,
    _scale_shaft,
    _shaft_best_effort,
    _shaft_offset,
)
from controllers.blockstep import (
    _COMPLETED,
    _NSTEPS,
    _REVS,
    clip_to_limit,
    clipped_command,
    load_slots,
    screen_sample,
    store_slots,
)
from controllers.fxlms import FxLMS, _kalman_gradient_step
from controllers.kalman import KalmanHarmonicEstimator, _kalman_step

__all__ = ["FxLMSBlockStepper"]

# slots of the scalar state vector: blockstep's (read and written by screen_sample),
# then this stepper's own
_SHAFT_OK, _LIMIT_ACTIVE, _N_SLOTS = _NSTEPS + 1, _NSTEPS + 2, _NSTEPS + 3


@njit(cache=True, error_model="numpy")
def _row_command(out, offset, u, row, i0, orders, limit):
    """:func:`controllers.blockstep.clipped_command` with the synthesis's ``cos(k phi)``,
    ``sin(k phi)`` read from the Kalman measurement row (``row[i0 + 2 j]``,
    ``row[i0 + 2 j + 1]``: :func:`controllers.kalman.fill_row` of the same phase and
    ``orders``, the same values) instead of computed again. Returns 0 (within the limit),
    1 (clipped) or -1 (non-finite)."""
    na = out.shape[0]
    for a in range(na):
        out[a] = 0.0
    for k in range(orders.shape[0]):  # _synthesise_into
        c = row[i0 + 2 * k]
        s = row[i0 + 2 * k + 1]
        for a in range(na):
            out[a] += u[k, a].real * c - u[k, a].imag * s
    ok = True
    for a in range(na):
        out[a] += offset[a]
        if not abs(out[a]) <= limit:
            ok = False
    if ok:
        return 0
    return clip_to_limit(out, limit)


@njit(cache=True, error_model="numpy", inline="always")
def _fxlms_sample(phase, speed, meas, jm, screen, ctl, rows, jo, out, resume):
    """``step`` for one engaged sample (state in place): tachometer ``phase`` [rad] and
    ``speed`` [rad/s], measurement row ``meas[jm]``; its command, clip flag, revolutions,
    weights, offset and limit flag into row ``jo`` of ``rows`` (``cmds``, ``clipped``,
    ``revs_out``, ``u_hist``, ``off_hist``, ``la_hist``); ``out``: work space (n_a,).
    ``screen``: ``S, lo, hi, fs, jump_lim, start_thr, has_mean, last_mean, y_ref,
    y_ref_seen, sums, sums2``; ``ctl``: the estimator's, the weights' and the limit rules'
    state and settings (``x`` .. ``limit``, as :meth:`FxLMSBlockStepper.run` passes them);
    tuples, so that the call has fewer than 30 arguments (numba's inliner needs it:
    Python 3.11 compiles a longer call as ``f(*args)``).

    Returns 0 for a sample ``step`` treats otherwise (nothing changed; or a non-finite
    command: ``step`` enters the fallback), 1 once processed, 2 for a sample that
    completes a revolution: its first half done -- the screen, the clock, the sums, the
    estimator step, as ``step`` does them before its revolution update
    (``HarmonicControllerBase._revolution``, Python) -- and the rest left for a call
    with ``resume`` (the adaptation step, the limit rules, the command)."""
    (S, lo, hi, fs, jump_lim, start_thr, has_mean, last_mean, y_ref, y_ref_seen, sums,
     sums2) = screen
    (x, P, x_prior, row, ph, orders, i0, nper, q, r, u, offset, TH, mu, leak, adapt_from,
     shaft_mode, managed, shaft_c, shaft_P, sign, m0, margin, mean_limit, peak, rms,
     limit) = ctl
    cmds, clipped, revs_out, u_hist, off_hist, la_hist = rows
    na = offset.shape[0]
    rv = S[_REVS]
    if not resume:
        # --- _screen, the clock, the revolution sums
        kind = screen_sample(meas, jm, phase, speed, S, lo, hi, fs, jump_lim, start_thr,
                             has_mean, last_mean, y_ref, y_ref_seen, sums, sums2, True)
        if kind == 0:
            return 0
        rv = S[_REVS]
        # --- _observe: the estimator step
        n_steps = S[_NSTEPS] + 1.0
        S[_NSTEPS] = n_steps
        _kalman_step(x, P, x_prior, row, ph, meas[jm], phase, orders, i0, q, r,
                     int(n_steps) % 64 == 0)
        if kind == 2:  # the revolution update comes next, in Python
            revs_out[jo] = rv
            clipped[jo] = False
            return 2
    revs_out[jo] = rv
    # --- _adapt: the gradient step, then _enforce_limits
    if rv >= adapt_from:
        _kalman_gradient_step(u, x, TH, mu, leak, i0, nper)
        if shaft_mode:
            status = _scale_shaft(u, shaft_c, shaft_P, margin, mean_limit, peak, rms)
            if status >= 0:
                S[_SHAFT_OK] = 1.0
                _shaft_offset(offset, u, shaft_c, shaft_P, sign, margin, mean_limit,
                              True, peak, rms)
                S[_LIMIT_ACTIVE] = 1.0 if status == 1 else 0.0
            elif shaft_mode == 2:  # Supervisor.least_unloaded in force
                S[_SHAFT_OK] = 0.0
                act = _shaft_best_effort(offset, u, shaft_c, shaft_P, sign, margin, m0,
                                         mean_limit, peak, rms)
                S[_LIMIT_ACTIVE] = 1.0 if act else 0.0
            else:
                S[_SHAFT_OK] = 0.0
                _managed_offset(offset, u, sign, m0, margin, mean_limit)
                if _limits_exceeded(u, offset, peak, rms):
                    act = _scale_managed(u, m0, min(margin, mean_limit), mean_limit,
                                         peak, rms)
                    _managed_offset(offset, u, sign, m0, margin, mean_limit)
                    S[_LIMIT_ACTIVE] = 1.0 if act else 0.0
                else:
                    S[_LIMIT_ACTIVE] = 0.0
        else:
            if managed:
                _managed_offset(offset, u, sign, m0, margin, mean_limit)
            if _limits_exceeded(u, offset, peak, rms):
                if managed:
                    act = _scale_managed(u, m0, min(margin, mean_limit), mean_limit,
                                         peak, rms)
                    _managed_offset(offset, u, sign, m0, margin, mean_limit)
                else:
                    act = _project_inplace(offset, u, peak, rms)
                S[_LIMIT_ACTIVE] = 1.0 if act else 0.0
            else:
                S[_LIMIT_ACTIVE] = 0.0
    # --- _command (the synthesis's cos / sin of each order's phase are the measurement
    # row's, which _kalman_step has just filled from the same phase and orders; a resumed
    # sample computes them, the same values)
    if resume:
        code = clipped_command(out, offset, u, phase, orders, limit)
    else:
        code = _row_command(out, offset, u, row, i0, orders, limit)
    if code < 0:
        return 0  # step() enters the fallback
    clipped[jo] = code == 1
    for a in range(na):
        cmds[jo, a] = out[a]
        off_hist[jo, a] = offset[a]
    for kk in range(u.shape[0]):
        for a in range(na):
            u_hist[jo, kk, a] = u[kk, a]
    la_hist[jo] = S[_LIMIT_ACTIVE] > 0.5
    return 1


def _same(obj: Any, name: str, owner: type) -> bool:
    return getattr(type(obj), name, None) is getattr(owner, name)


class FxLMSBlockStepper:
    """Compiled-loop companion of an :class:`~controllers.fxlms.FxLMS` (module
    docstring). ``fused = True`` tells ``acsr.simulate`` to call :meth:`run` with the
    plant's sample kernel instead of the plan / consume protocol of
    :class:`~controllers.blockstep.HarmonicBlockStepper`.

    Parameters
    ----------
    controller : FxLMS
        The controller, reset (``controller.reset(info)``) before :meth:`run`.
    """

    fused = True

    def __init__(self, controller: Any) -> None:
        if not isinstance(controller, FxLMS):
            raise ValueError(f"FxLMSBlockStepper: controller must be an FxLMS, got "
                             f"{type(controller).__name__}")
        self.c = controller
        self._S = np.zeros(_N_SLOTS)
        self._n = 0
        self._alloc(256)

    def _alloc(self, n: int) -> None:
        c = self.c
        m, na = (len(c.orders), c.n_a) if c.info is not None else (1, 1)
        self._n = n
        self._cmds = np.empty((n, na))
        self._clipped = np.zeros(n, dtype=np.bool_)
        self._revs = np.empty(n)
        self._u_hist = np.empty((n, m, na), complex)
        self._off_hist = np.empty((n, na))
        self._la_hist = np.zeros(n, dtype=np.bool_)

    # ---------------------------------------------------------------- eligibility
    def supported(self) -> bool:
        """The configuration allows the compiled loop at all: FxLMS's own per-sample
        methods, ``error="kalman"`` without online identification, the compiled Kalman
        update, the phase clock, one actuator."""
        c = self.c
        if c.info is None or c.error != "kalman" or c._identify or c.n_a != 1:
            return False
        base = HarmonicControllerBase
        for name in ("step", "_revolution", "_finish_sample", "_screen", "_command",
                     "_enforce_limits", "_limit",
                     "_limit_shaft", "_limit_managed", "_update_offset"):
            if not _same(c, name, base):
                return False
        for name in ("_observe", "_adapt"):
            if not _same(c, name, FxLMS):
                return False
        est = c.estimator
        return (type(est) is KalmanHarmonicEstimator and not est.use_filterpy_update
                and type(c.clock) is PhaseClock)

    def ready(self) -> bool:
        """The state is one where ``step``'s regular path applies (engaged, no
        fallback, no bad-sample run or re-identification pending, the path estimate in
        use, arrays of the kernel's types)."""
        c = self.c
        if c._sup_state != "engaged" or c.fallback or c._bad_run or c._ident is not None \
                or not c.path_ready or c._identify or c.error != "kalman":
            return False
        kf = c.estimator.kf
        x, P = kf.x, kf.P
        ok = (x.ndim == 1 and x.dtype == np.float64 and x.flags.c_contiguous
              and P.dtype == np.float64 and P.flags.c_contiguous
              and c.u.dtype == np.complex128 and c.u.flags.c_contiguous
              and c.offset.dtype == np.float64 and c.offset.flags.c_contiguous
              and c._TH.dtype == np.complex128 and c._TH.flags.c_contiguous)
        if ok and c._shaft_c is not None:
            ok = (c._shaft_c.dtype == np.complex128 and c._shaft_P.dtype == np.complex128
                  and c._shaft_c.flags.c_contiguous and c._shaft_P.flags.c_contiguous)
        return ok

    # ---------------------------------------------------------------- state
    def _load(self) -> np.ndarray:
        c, S = self.c, self._S
        load_slots(c, S)
        S[_SHAFT_OK] = float(c._shaft_ok)
        S[_LIMIT_ACTIVE] = float(c.limit_active)
        return S

    def _store(self, n: int, t_last: float) -> np.ndarray:
        """Write the scalar state back after ``n`` committed samples; their clip counts."""
        c, S = self.c, self._S
        clipped = self._clipped[:n]
        # (no clip in the call, the common case: the count as it is, without the cumsum,
        # as HarmonicBlockStepper.consume does)
        clips = (np.full(n, c.clip_count, dtype=np.int64) if not np.count_nonzero(clipped)
                 else c.clip_count + np.cumsum(clipped, dtype=np.int64))
        if n:
            store_slots(c, S, t_last, clips[-1], *c.estimator._state())
            c.clock.completed = int(S[_COMPLETED])  # (a revolution sample's first half)
            c._shaft_ok = bool(S[_SHAFT_OK] > 0.5)
            c.limit_active = bool(S[_LIMIT_ACTIVE] > 0.5)
        return clips

    def _kernel_state(self, n: int) -> tuple[tuple, tuple, tuple]:
        """The compiled loop's state and settings for a call of ``n`` samples, as
        :func:`_fxlms_sample` takes them: ``(screen, ctl, rows)`` (scalar slots loaded
        from the controller, row buffers of at least ``n`` rows)."""
        c = self.c
        if n > self._n or self._u_hist.shape[1:] != c.u.shape:
            self._alloc(max(n, 256))
        est = c.estimator
        x, P = est._state()
        S = self._load()
        sup = c.supervisor
        w_nom = 2.0 * math.pi * c.info.nominal_frequency_hz
        info = c.info
        has_mean = c.last_mean is not None
        last_mean = np.asarray(c.last_mean if has_mean else c._sum, dtype=float)
        # 0: no shaft rule; 1: the shaft rule with the command rule where no scale loads
        # the shaft; 2: with the least-unloaded scale there (c._least_unloaded)
        shaft_mode = 0 if c._shaft_c is None else (2 if c._least_unloaded else 1)
        empty = np.zeros((1, 1), complex)
        screen = (S, sup.speed_range[0] * w_nom, sup.speed_range[1] * w_nom, float(c.fs),
                  math.radians(sup.phase_jump_deg), c.start_revolutions + 1.0 - 1e-9,
                  has_mean, last_mean, c._y_ref, c._y_ref_seen, c._sum, c._sum2)
        ctl = (x, P, est._x_prior, est._row, est._ph, est.orders, est._i0,
               est.n_per_channel, est._q, est._r, c.u, c.offset, c._TH, c.mu,
               float(c._leak), float(c.start_revolutions), shaft_mode,
               c.offset_mode in ("managed", "shaft"), c._shaft_c if shaft_mode else empty,
               c._shaft_P if shaft_mode else empty, float(c.sign),
               abs(float(info.offset_torque_nm)), float(c.offset_margin_nm),
               float(c.mean_limit), float(info.torque_limit_nm),
               float(info.rms_torque_limit_nm), float(info.torque_limit_nm))
        rows = (self._cmds, self._clipped, self._revs, self._u_hist, self._off_hist,
                self._la_hist)
        return screen, ctl, rows

    def lane_args(self, k0: int, k1: int, wrapped: np.ndarray, speeds: np.ndarray,
                  hist: np.ndarray, noise: np.ndarray | None, sidx: np.ndarray,
                  outputs: np.ndarray, meas: np.ndarray, resume: bool) -> tuple:
        """This run's tuple for one lane of :func:`acsr._fxlms_lanes.lanes_loop`, which
        runs samples ``k0 ..`` (at most ``k1 - 1``) of it as :meth:`run` would (the same
        arrays; the plant's state and arguments go to the lane block); then
        :meth:`lane_finish`."""
        screen, ctl, rows = self._kernel_state(k1 - k0)
        has_noise = noise is not None
        nz = noise if has_noise else np.zeros((1, 1))
        return (hist, nz, has_noise, sidx, outputs, meas, wrapped, speeds, screen, ctl,
                rows, np.empty(self.c.offset.shape[0]), np.empty((1, meas.shape[1])),
                bool(resume))

    def lane_finish(self, done: int, code: int, t_start: np.ndarray, k0: int
                    ) -> tuple[np.ndarray, np.ndarray]:
        """After a lane call of ``done`` samples from ``k0`` that left with ``code``
        (:meth:`run`'s codes; 4: paused before sample ``k0 + done``, nothing done for
        it): the scalar state written back, as :meth:`run` does; per sample whose update
        ran the clock's revolutions and the clip count."""
        n_ctl = done + (1 if code in (1, 2, 3) else 0)
        clips = self._store(n_ctl, float(t_start[k0 + n_ctl - 1]) if n_ctl else 0.0)
        return self._revs[:n_ctl].copy(), clips

    # ---------------------------------------------------------------- run
    def run(self, loop_kernel: Any, plant_args: tuple, state: np.ndarray, k0: int, k1: int,
            t_start: np.ndarray, dt: float, phase0: np.ndarray, omega: np.ndarray,
            orders: np.ndarray, amplitudes: np.ndarray, phases: np.ndarray,
            wrapped: np.ndarray, speeds: np.ndarray, hist: np.ndarray,
            noise: np.ndarray | None, sidx: np.ndarray, outputs: np.ndarray,
            meas: np.ndarray, resume: bool = False
            ) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray]:
        """Samples ``k0 .. k1 - 1`` of ``acsr.simulate``'s loop in one compiled call
        (module docstring).

        ``loop_kernel``: the compiled loop for the plant's sample kernel
        (:func:`acsr._fxlms_loop.loop_kernel_for`); ``plant_args``: ``(p, rtol, scale,
        bound, max_steps)``, its trailing arguments. The loop's arrays: ``t_start``
        [s], ``phase0`` [rad], ``omega`` [rad/s] (drive), ``wrapped`` [rad], ``speeds``
        [rad/s] (tachometer), ``hist`` (true sensor outputs, rows written), ``noise``
        (or None), ``outputs`` and ``meas`` (rows written). ``resume``: sample ``k0``
        is a revolution sample whose first half the last call did (code 3) and whose
        revolution update has run since: it starts at its adaptation step.

        Returns ``(n, code, state, revolutions, clip_count)``: the samples done, the
        loop kernel's code (3: sample ``k0 + n`` completes a revolution, its first half
        done, ``meas`` row written), the plant state after them, and per sample whose
        update ran the clock's revolutions and the clip count."""
        n = k1 - k0
        p, rtol, scale, bound, max_steps = plant_args
        screen, ctl, rows = self._kernel_state(n)
        y = np.array(state, dtype=float)
        has_noise = noise is not None
        nz = noise if has_noise else np.zeros((1, 1))
        done, code = loop_kernel(
            y, np.empty_like(y), t_start, float(dt), phase0, omega, orders, amplitudes,
            phases, p, rtol, scale, bound, max_steps, int(k0), int(k1), hist, nz,
            has_noise, sidx, outputs, meas, wrapped, speeds, *screen, *ctl, *rows,
            bool(resume))
        done, code = int(done), int(code)
        n_ctl = done + (1 if code else 0)  # samples whose controller update ran
        clips = self._store(n_ctl, float(t_start[k0 + n_ctl - 1]) if n_ctl else 0.0)
        return done, code, y, self._revs[:n_ctl].copy(), clips

    def command(self, j: int) -> np.ndarray:
        """The command [N m] of sample ``j`` of the last :meth:`run`, shape (n_a,)."""
        return self._cmds[j].copy()

    def commands(self, n: int) -> np.ndarray:
        """The commands [N m] of the first ``n`` samples of the last :meth:`run`, (n,
        n_a) (a view, valid until the next call)."""
        return self._cmds[:n]

    def diagnostics_at(self, rows: list[int], revolutions: np.ndarray,
                       clip_count: np.ndarray, base: dict[str, Any]) -> list[dict[str, Any]]:
        """``controller.diagnostics()`` as it read after each sample ``j`` in ``rows`` of
        the last :meth:`run` (``base``: the dict at the call's end; the weights, offset,
        limit flag, revolutions and clip count are the sample's)."""
        c = self.c
        u = self._u_hist[rows]
        deg = np.degrees(np.angle(u))  # (abs: per element, as the scalar path rounds it)
        names = [(i, a, f"u_abs_nm_h{k}_a{a}", f"u_phase_deg_h{k}_a{a}")
                 for i, k in enumerate(c.orders.astype(int)) for a in range(c.n_a)]
        out = []
        for r, j in enumerate(rows):
            d = dict(base)
            for i, a, na, nd in names:
                d[na] = float(abs(u[r, i, a]))
                d[nd] = float(deg[r, i, a])
            for a in range(c.n_a):
                d[f"offset_nm_a{a}"] = float(self._off_hist[j, a])
            d["limit_active"] = bool(self._la_hist[j])
            d["revolutions"] = float(revolutions[j])
            d["clip_count"] = int(clip_count[j])
            out.append(d)
        return out
