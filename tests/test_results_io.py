"""Result.save keeps the name it is given, refuses what only pickle could store, and
Result.load names the file in every error."""

import numpy as np
import pytest

from acsr import Result


def _r():
    return Result(np.arange(4.0), {"x": np.arange(4.0)}, {"a": 1})


def test_save_keeps_the_name_and_appends_npz_only_without_a_suffix(tmp_path):
    assert _r().save(tmp_path / "a.npz") == tmp_path / "a.npz"
    assert _r().save(tmp_path / "b") == tmp_path / "b.npz"
    with pytest.raises(ValueError, match="x.json"):
        _r().save(tmp_path / "x.json")
    assert not (tmp_path / "x.json.npz").exists() and not (tmp_path / "x.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "b.npz"]  # no temp left
    back = Result.load(tmp_path / "b")
    np.testing.assert_array_equal(back["x"], np.arange(4.0)) and back.metadata == {"a": 1}


def test_object_arrays_are_refused_and_nothing_is_written(tmp_path):
    r = Result(np.arange(2.0), {"o": np.array([{"k": 1}, None], dtype=object)})
    with pytest.raises(ValueError, match="'signal/o'.*object"):
        r.save(tmp_path / "o.npz")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content", [b"", b"not a zip", b"PK\x03\x04truncated"])
def test_load_errors_name_the_file(tmp_path, content):
    p = tmp_path / "bad.npz"
    p.write_bytes(content)
    with pytest.raises(ValueError, match="bad.npz"):
        Result.load(p)
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        Result.load(tmp_path / "missing.npz")


def test_a_valid_npz_that_is_not_a_result_is_named(tmp_path):
    p = tmp_path / "other.npz"
    np.savez(p, y=np.zeros(3))
    with pytest.raises(ValueError, match="other.npz.*not a Result file"):
        Result.load(p)


def test_a_failed_result_survives_save_and_load(tmp_path):
    from acsr import Scenario, simulate
    from tests._toy import ConstantController, ToyPlant

    r = simulate(ToyPlant(blow_up_at=0.02), ConstantController(0.0), Scenario(duration_s=0.05),
                 on_error="return")
    back = Result.load(r.save(tmp_path / "failed.npz"))
    assert back.failed and back.time.size == 40 and "non-finite" in back.metadata["error"]
