"""Why HHC does not find the lost actuator that the QP finds (issue 13, airframe_failure).

Both controllers run the same two loss tests (:class:`controllers._mimo.
ActuatorFailureDetector` on the block-rate phasors, :class:`controllers._mimo.
ModelFailureDetector` on the internal model's residual). This probe records what the
phasor test is given at every update (sensor phasors ``z``, command phasors ``u``, the
T-matrix, the weights) in the ``airframe_failure`` scenario (strut 2 unpowered at
revolution 40 of 80) and in the same runs without the loss (60 revolutions), for HHC and
the QP, with and without the online T identification, at 100 / 90 / 80 % rotor speed,
and evaluates the test's statistic offline:

* ``innovation`` -- ``|r| / |T u|`` with ``r = z_n - z_{n-k} - T (u_n - u_{n-k})``
  (``k = 1``: the detector's; ``k = 2, 3``: the innovation accumulated over the last
  two / three updates, in which a loss part-way through a block shows whole);
* ``explained`` -- the best single-actuator hypothesis ``-T_a u_{n,a}``'s explained
  fraction of ``|r|^2`` among those with a fitted coefficient in ``[0.5, 1.5]`` (the
  whole command lost), the detector's discriminating statistic (threshold 0.8; 0 where
  the innovation is below the detector's gate, 0.05);
* ``share`` -- ``|T_a u_a| / |T u|`` of the failed actuator, the loss's size;
* ``command_step`` -- the largest per-update command change ``max |du|`` [N m].

Over the updates after the start-up (the detector's ``min_updates``) and before the loss
("null": what an intact airframe gives) and over revolutions 40-52 ("loss"). A test that
finds HHC's loss needs a statistic whose loss values lie above every null value.

Run: ``python -m experiments._failure_detect_probe`` (JSON on stdout; 24 closed-loop runs
of the nonlinear airframe, about a minute).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from acsr.scenarios import Fault
from controllers import HHC, ActuatorFailureDetector, QPAllocator

__all__ = ["record", "statistic", "probe"]

F0 = 18.0
FS = 1000.0
FAILED = 1


def record(name: str, identified: bool, speed_ratio: float, fail: bool) -> dict[str, Any]:
    """One closed-loop run; the phasor test's inputs at every update (``observe``'s
    arguments, the health and check count before the call)."""
    from experiments.airframe_control import (
        PLANT_MODEL,
        airframe_scenario,
        make_airframe,
        run_loop,
    )

    af, plant = make_airframe(PLANT_MODEL)
    revs = 80.0 if fail else 60.0
    t_fail = (revs / 2) / (F0 * speed_ratio)
    faults = (Fault("actuator_gain", t_fail, 0.0, FAILED),) if fail else ()
    sc = airframe_scenario(af, speed_ratio, revs, faults=faults)
    kw = {"t_identification": "rls"} if identified else {}
    c = QPAllocator(**kw) if name == "qp" else HHC(**kw)
    rows: list[tuple] = []
    orig = ActuatorFailureDetector.observe

    def observe(self: ActuatorFailureDetector, t: float, z: np.ndarray, u: np.ndarray,
                T: np.ndarray, weights: np.ndarray) -> int | None:
        rows.append((t, np.array(z), np.array(u), np.array(T), np.array(weights),
                     self.alive.copy(), self.n_checks, self.min_updates))
        return orig(self, t, z, u, T, weights)

    ActuatorFailureDetector.observe = observe  # type: ignore[method-assign]
    try:
        run_loop(plant, c, sc, FS)
    finally:
        ActuatorFailureDetector.observe = orig  # type: ignore[method-assign]
    return {"rows": rows, "detected": [int(a) for a in np.flatnonzero(~c.alive)],
            "detection_time_s": float(c.failure_time_s[FAILED]), "t_fail": t_fail}


def statistic(rows: list[tuple], n: int, k: int) -> dict[str, float]:
    """The phasor test's statistic at update ``n`` against update ``n - k``."""
    t, z, u, T, w, alive, _, _ = rows[n]
    z0, u0 = rows[n - k][1], rows[n - k][2]
    sw = np.sqrt(w)[None, :]
    r = ((z - z0 - np.einsum("ksa,ka->ks", T, (u - u0) * alive[None, :])) * sw).ravel()
    tot = (np.einsum("ksa,ka->ks", T, u * alive[None, :]) * sw).ravel()
    rn, tn = float(np.vdot(r, r).real), float(np.vdot(tot, tot).real)
    q_ok = 0.0
    for a in np.flatnonzero(alive):
        h = (-(T[:, :, a] * u[:, a][:, None]) * sw).ravel()
        hh = float(np.vdot(h, h).real)
        if hh <= 0 or rn <= 0:
            continue
        c = float(np.vdot(h, r).real) / hh
        q = 1.0 - float(np.linalg.norm(r - c * h) ** 2) / rn
        if 0.5 <= c <= 1.5:
            q_ok = max(q_ok, q)
    inn = math.sqrt(rn / tn) if tn > 0 else 0.0
    if inn <= 0.05:  # the detector's innovation gate (innovation_ratio)
        q_ok = 0.0
    h1 = (T[:, :, FAILED] * u[:, FAILED][:, None] * sw).ravel()
    return {"innovation": inn, "explained": q_ok,
            "share": math.sqrt(float(np.vdot(h1, h1).real) / tn) if tn > 0 else 0.0,
            "command_step": float(np.abs(u - rows[n - 1][2]).max())}


def probe() -> dict[str, Any]:
    """Null and loss distributions of the statistics per run (see the module doc)."""
    out: dict[str, Any] = {}
    for ratio in (1.0, 0.9, 0.8):
        for fail in (True, False):
            for name in ("hhc", "qp"):
                for ident in (True, False):
                    rec = record(name, ident, ratio, fail)
                    rows = rec["rows"]
                    key = (f"{name}{'_identified' if ident else ''}_{int(round(ratio * 100))}"
                           f"pct_{'loss' if fail else 'intact'}")
                    entry: dict[str, Any] = {"detected": rec["detected"],
                                             "detection_time_s": rec["detection_time_s"]}
                    for k in (1, 2, 3):
                        null, loss = [], []
                        for n in range(k, len(rows)):
                            t, alive, checks, min_up = rows[n][0], rows[n][5], rows[n][6], \
                                rows[n][7]
                            # the detector tests from check min_updates + 1 on (the
                            # reference then min_updates checks in)
                            if not alive.all() or checks - (k - 1) < min_up:
                                continue
                            rev = t * F0 * ratio
                            s = statistic(rows, n, k)
                            if rev < 40.0 or not fail:
                                null.append(s)
                            elif rev < 52.0:
                                loss.append(s)
                        e: dict[str, Any] = {}
                        for part, vals in (("null", null), ("loss", loss)):
                            if not vals:
                                continue
                            e[part] = {
                                "innovation_median": float(np.median(
                                    [v["innovation"] for v in vals])),
                                "innovation_max": max(v["innovation"] for v in vals),
                                "explained_max": max(v["explained"] for v in vals),
                                "share_median": float(np.median([v["share"] for v in vals])),
                                "command_step_median_nm": float(np.median(
                                    [v["command_step"] for v in vals]))}
                        entry[f"lag_{k}"] = e
                    out[key] = entry
    return out


if __name__ == "__main__":
    print(json.dumps(probe(), indent=1))
