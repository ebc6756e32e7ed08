"""Kill tests: a real process killed at random moments while saving never leaves a file
that loads as valid but partial (Result.save, Scenario.save_toml, params.save_toml)."""

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from acsr import Result

_ROOT = str(Path(__file__).resolve().parents[1])

_WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from acsr import Result, Scenario
    from acsr.params import EHAParams, save_toml
    kind, path, gen = sys.argv[1], sys.argv[2], 0
    n = 200_000
    while True:
        gen += 1
        if kind == "result":
            sig = {"a": np.full(n, float(gen)), "b": np.arange(n) * float(gen)}
            Result(np.arange(n, dtype=float), sig, {"generation": gen}).save(path)
        elif kind == "scenario":
            Scenario(seed=gen).save_toml(path)
        else:
            save_toml(EHAParams.table_5_2(), path)
        print(gen, flush=True)
""")


def _kill_at_random(kind, path, tmp_path, rng, n_kills):
    outcomes = {"complete": 0, "absent": 0}
    for i in range(n_kills):
        env = dict(os.environ)  # this tree's acsr, not an installed one
        env["PYTHONPATH"] = os.pathsep.join([_ROOT, env.get("PYTHONPATH", "")])
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, kind, str(path)],
                                stdout=subprocess.PIPE, cwd=str(tmp_path), env=env)
        # wait for the first write, then kill after a random extra delay
        proc.stdout.readline()
        time.sleep(float(rng.uniform(0.0, 0.25)))
        proc.kill()
        proc.wait()
        if not path.exists():
            outcomes["absent"] += 1
            continue
        if kind == "result":
            r = Result.load(path)  # must load: never partial
            g = r.metadata["generation"]
            np.testing.assert_array_equal(r["a"], np.full(200_000, float(g)))
            np.testing.assert_array_equal(r["b"], np.arange(200_000) * float(g))
        elif kind == "scenario":
            from acsr import Scenario

            Scenario.load_toml(path)
        else:
            from acsr.params import load_toml

            load_toml(path)
        outcomes["complete"] += 1
        # no temporary files left to be mistaken for results? they are dot-files with
        # .tmp in the name; a killed writer may leave one, never under the real name
        assert all(".tmp" in p.name for p in path.parent.iterdir() if p != path)
    return outcomes


@pytest.mark.parametrize("kind, suffix", [("result", ".npz"), ("scenario", ".toml"),
                                          ("params", ".toml")])
def test_killed_writer_never_leaves_a_partial_file(kind, suffix, tmp_path):
    rng = np.random.default_rng(15)
    path = tmp_path / f"out{suffix}"
    n = 3 if kind == "result" else 2
    out = _kill_at_random(kind, path, tmp_path, rng, n_kills=n)
    assert out["complete"] == n  # the first write finished before every kill
