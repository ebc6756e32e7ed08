"""Dispatch of FxLMS's compiled-loop calls of a ``simulate_many`` round onto the lane kernel
(:func:`acsr._fxlms_lanes.lanes_loop`).

``acsr.study``'s lane batcher hands :class:`FxLMSLanes` the :class:`acsr.loop.FusedRequest`
of a round (every live FxLMS run waiting on its next compiled call). Requests whose runs
share a drive (the content of the time base and drive arrays: one drive Taylor table for
all), integrator tolerance and step limit, on the EHA's one-sample kernel
(:func:`acsr._fxlms_loop._run_eha`) with plants the lanes support
(:func:`plants._eha_lanes.lanes_supported`) in torque mode (the lane loop's one
specialisation), at least :data:`MIN_LANES` of them, go to the
lanes in blocks of up to :data:`plants._eha_lanes.NL` (evenly split); each run's lane
starts at its own sample. The others -- and all of them should a lane call fail to build
-- run their own compiled loop (``request.run()``), as before. Either way each reply is
what ``request.run()`` would return, bit for bit (``tests/test_fxlms_lanes.py``), or code
4 (paused, nothing done for the next sample: the run asks again).
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from plants._eha_kernel import N_ERR, N_PARAM, N_STATE, P_VOLTAGE

__all__ = ["FxLMSLanes", "MIN_LANES"]

#: fewest runs sharing a drive that go to the lanes (fewer: each its own compiled loop;
#: the figure of acsr.study.LANE_MIN_RUNS for HHC's blocks)
MIN_LANES = 6


def _drive_key(r: Any) -> str:
    """A digest of the run's time base and drive (what the lanes' drive table depends on)."""
    h = hashlib.sha256(np.array([r.t_start[0] if r.t_start.shape[0] else 0.0, r.dt,
                                 float(r.phase0.shape[0])]).tobytes())
    for a in (r.t_start, r.phase0, r.omega, r.orders, r.amplitudes, r.phases):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


class FxLMSLanes:
    """Callable on a list of :class:`acsr.loop.FusedRequest`, returning their replies
    (module docstring). ``counts``: the lanes' trials, the lane slots of their intervals
    and the lane-samples so far (the sync loss -- lanes waiting for the slowest to finish
    an interval -- is ``1 - counts[0] / counts[1]``); ``calls``: lane calls; ``failure``:
    why a lane call failed ('' if none did; from then on every request runs alone)."""

    def __init__(self) -> None:
        self._drive: dict[int, tuple[Any, str]] = {}  # id(phase0) -> (phase0, key)
        self._tables: dict[str, tuple[np.ndarray, int, int]] = {}
        self._why: dict[tuple, str] = {}  # (drive key, ids of the plant vectors) -> why not
        self._cbuf = np.empty((0, 0))
        self.counts = np.zeros(3)
        self.calls = 0
        self.failure = ""

    def _key(self, r: Any) -> str:
        hit = self._drive.get(id(r.phase0))
        if hit is not None and hit[0] is r.phase0:
            return hit[1]
        key = _drive_key(r)
        self._drive[id(r.phase0)] = (r.phase0, key)
        return key

    def _table(self, key: str, r: Any) -> tuple[np.ndarray, int, int]:
        """The drive's Taylor table, its lowest degree and evaluation degree (per drive)."""
        from plants._eha_lanes import _drive_bucket, drive_taylor_table

        tab = self._tables.get(key)
        if tab is None:
            o, a, f = (np.ascontiguousarray(np.asarray(v, dtype=float).reshape(-1))
                       for v in (r.orders, r.amplitudes, r.phases))
            taylor, low = drive_taylor_table(float(r.dt), np.ascontiguousarray(r.phase0),
                                             np.ascontiguousarray(r.omega), o, a, f)
            tab = self._tables[key] = (taylor, int(low), int(_drive_bucket(taylor)))
        return tab

    def _why_not(self, key: str, reqs: list[Any], js: list[int], low: int) -> str:
        """'' when the lanes take these runs' plants, else why not (kept per plant set)."""
        from plants._eha_lanes import lanes_supported

        pk = (key, tuple(id(reqs[j].fused[1][0]) for j in js))
        why = self._why.get(pk)
        if why is None:
            if len(self._why) >= 64:
                self._why.clear()
            params = np.stack([reqs[j].fused[1][0] for j in js])
            # the lane loop is compiled for the torque mode alone (acsr._fxlms_lanes)
            why = "voltage mode" if (params[:, P_VOLTAGE] > 0.5).any() else \
                lanes_supported(params, np.array([low]))
            self._why[pk] = why
        return why

    def __call__(self, reqs: list[Any]) -> list[Any]:
        from acsr._fxlms_loop import _run_eha
        from plants._eha_lanes import NL

        replies: list[Any] = [None] * len(reqs)
        groups: dict[tuple, list[int]] = {}
        for j, r in enumerate(reqs):
            kern, (_, rtol, _, _, max_steps) = r.fused
            if self.failure or kern is not _run_eha or r.k1 <= r.k0 \
                    or not r.stepper.ready():
                replies[j] = r.run()
                continue
            groups.setdefault((self._key(r), float(rtol), int(max_steps)), []).append(j)
        for (key, rtol, max_steps), js in groups.items():
            taylor, low, dpad = self._table(key, reqs[js[0]])
            if len(js) < MIN_LANES or self._why_not(key, reqs, js, low):
                for j in js:
                    replies[j] = reqs[j].run()
                continue
            n_blocks = -(-len(js) // NL)
            size = -(-len(js) // n_blocks)
            for b in range(n_blocks):
                part = js[b * size:(b + 1) * size]
                if len(part) < MIN_LANES or self.failure:
                    for j in part:
                        replies[j] = reqs[j].run()
                    continue
                self._run(reqs, part, replies, taylor, dpad, rtol, max_steps)
        return replies

    def _run(self, reqs: list[Any], js: list[int], replies: list[Any], taylor: np.ndarray,
             dpad: int, rtol: float, max_steps: int) -> None:
        """One lane call for the runs ``js`` (at most NL), their replies into ``replies``."""
        from acsr._fxlms_lanes import lanes_loop
        from plants._eha_lanes import NL

        m = len(js)
        lanes = tuple(reqs[j].stepper.lane_args(*reqs[j].lane_inputs()) for j in js)
        lanes += (lanes[0],) * (NL - m)  # padding: never touched
        Y = np.empty((NL, N_STATE))
        P2 = np.empty((NL, N_PARAM))
        SC2 = np.empty((NL, N_ERR))
        BD2 = np.empty((NL, N_ERR))
        k0 = np.zeros(NL, dtype=np.int64)
        k1 = np.zeros(NL, dtype=np.int64)
        for row in range(NL):
            r = reqs[js[row if row < m else 0]]
            p, _, scale, bound, _ = r.fused[1]
            P2[row] = p
            SC2[row] = scale
            BD2[row] = bound
            Y[row] = r.state
            if row < m:
                k0[row] = r.k0
                k1[row] = r.k1
        n = int(k1.max())
        if self._cbuf.shape[1] < n:
            self._cbuf = np.empty((NL, max(n, 2 * self._cbuf.shape[1])))
        done = np.zeros(NL, dtype=np.int64)
        code = np.zeros(NL, dtype=np.int64)
        r0 = reqs[js[0]]
        try:
            lanes_loop(lanes, m, k0, k1, float(r0.t_start[0]), float(r0.dt), r0.phase0,
                       r0.omega, taylor, dpad, Y, P2, SC2, BD2, rtol, max_steps,
                       max(1, (m + 1) // 2), self._cbuf, done, code, self.counts)
        except Exception as exc:  # noqa: BLE001 - the lanes are only a speed-up: a call
            # that fails fails in its typing, before any lane ran (e.g. runs whose
            # controller state has other array types), so each run can still run alone
            self.failure = f"{type(exc).__name__}: {exc}"
            for j in js:
                replies[j] = reqs[j].run()
            return
        self.calls += 1
        for row, j in enumerate(js):
            r = reqs[j]
            d, c = int(done[row]), int(code[row])
            revs, clips = r.stepper.lane_finish(d, c, r.t_start, r.k0)
            replies[j] = (d, c, Y[row].copy(), revs, clips)
