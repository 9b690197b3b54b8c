"""The one train-or-load rule: reuse a checkpoint whose key matches, train again otherwise."""
import numpy as np
import pytest
import torch

from pedphone_lib import checkpoints


def _rule(tmp_path, key, calls, force=False, said=None):
    def train():
        calls.append(key)
        return {"format": "t/1", "key": None, "w": torch.ones(2), "n": np.int64(3)}

    def save(model, path):
        model["key"] = key
        checkpoints.write(path, model)

    return checkpoints.train_or_load(tmp_path / "m.pt", key, lambda p: checkpoints.read(p, "t/1", "test model"),
                                     lambda m: m["key"], train, save, force=force,
                                     log=(said.append if said is not None else lambda m: None))


def test_a_matching_key_is_reused_and_anything_else_trains_again(tmp_path):
    calls, said = [], []
    m, reused = _rule(tmp_path, "A", calls)
    assert not reused and calls == ["A"]
    m, reused = _rule(tmp_path, "A", calls, said=said)
    assert reused and calls == ["A"] and m["n"] == 3 and isinstance(m["n"], int)   # numpy made plain
    assert "unchanged, reusing it" in said[-1]
    _, reused = _rule(tmp_path, "B", calls, said=said)
    assert not reused and calls == ["A", "B"] and "changed since it was trained" in said[-1]
    _, reused = _rule(tmp_path, "B", calls, force=True)
    assert not reused and calls == ["A", "B", "B"]
    (tmp_path / "m.pt").write_bytes(b"not a checkpoint")
    _, reused = _rule(tmp_path, "B", calls, said=said)
    assert not reused and "training it again" in said[-1]


def test_read_refuses_another_format_and_a_missing_file(tmp_path):
    checkpoints.write(tmp_path / "x.pt", {"format": "other/1"})
    with pytest.raises(ValueError, match="is not a pedphone test model"):
        checkpoints.read(tmp_path / "x.pt", "t/1", "test model")
    with pytest.raises(FileNotFoundError, match="test model .*nothing.pt does not exist"):
        checkpoints.read(tmp_path / "nothing.pt", "t/1", "test model")
