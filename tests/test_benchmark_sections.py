"""experiments.benchmark as registered sections: selection with requirements, one-line
registration of a new section (its keys and table rows)."""

from __future__ import annotations

import pytest

from experiments import ExperimentConfig, benchmark


def test_selection_pulls_in_requirements_in_order():
    names = [s.name for s in benchmark._select(("closed_loop",))]
    assert names == ["headline", "closed_loop"]
    full = [s.name for s in benchmark._select(None)]
    assert full == [s.name for s in benchmark.SECTIONS]
    assert full.index("headline_summary") > full.index("batch_pass_3")
    with pytest.raises(ValueError, match="unknown"):
        benchmark._select(("nope",))


def test_a_registered_section_writes_its_keys_and_rows(tmp_path, monkeypatch):
    def fake(bench):
        bench.summary["fake_realtime_factor"] = 2.5 if bench.quick else 0.0
        bench.row("fake plant", "2.5 x real time", ">= 1", "met")

    sections = list(benchmark.SECTIONS)
    monkeypatch.setattr(benchmark, "SECTIONS", sections)
    sections.append(benchmark.Section("fake", fake))  # the one line a helper adds
    config = ExperimentConfig(name="benchmark", quick=True, out=tmp_path,
                              options={"sections": ("fake",)})
    summary = benchmark.run(config)
    spent = summary.pop("section_times_s")  # each section's own time, and only theirs
    assert list(spent) == ["fake"] and 0.0 <= spent["fake"]["cpu"] and 0.0 < spent["fake"]["wall"]
    assert summary == {"fake_realtime_factor": 2.5}
    table = (tmp_path / "benchmark" / "benchmark_table.txt").read_text()
    assert "fake plant" in table and "2.5 x real time" in table
