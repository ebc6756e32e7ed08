"""acsr.precompile: input checks, a group in its own process, the stamp rule."""

from __future__ import annotations

import pytest

from acsr import precompile as pc


def test_unknown_group_and_bad_jobs_are_refused_before_work():
    with pytest.raises(ValueError, match="'nope'"):
        pc.precompile(["nope"])
    for jobs in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="jobs"):
            pc.precompile(["piezo"], jobs=jobs)


def test_stamp_follows_the_sources_and_a_partial_run_writes_none(tmp_path, monkeypatch):
    stamp = tmp_path / "stamp"
    monkeypatch.setattr(pc, "_stamp_file", lambda: str(stamp))
    current = pc.sources_stamp()
    assert len(current) == 64 and current == pc.sources_stamp()
    stamp.write_text(current + "\n")
    assert pc.precompile_if_stale() is None  # current: nothing runs
    stamp.write_text("an older tree\n")
    times = pc.precompile_if_stale(["piezo"], jobs=1)  # stale: the group runs
    assert set(times) == {"piezo"} and times["piezo"] > 0.0
    assert stamp.read_text() == "an older tree\n"  # not every group: no stamp


def test_command_line_rejects_an_unknown_group(capsys):
    assert pc.main(["--groups", "lanes,nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_a_failing_group_is_reported_by_name_with_its_error():
    # the group's process fails (no such workload): the error names it and carries the
    # process's own traceback
    with pytest.raises(RuntimeError, match=r"group 'no_such_group' failed[\s\S]*KeyError"):
        pc._run_group("no_such_group")
