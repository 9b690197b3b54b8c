"""Pose stage pipeline: checkpoints reused when nothing changed, retrained when a setting
changes; estimates files with the contract's keys; a clear error when an input is missing."""
import numpy as np
import pytest
import torch

from pedphone_lib import paths
from pedphone_lib.constants import N_JOINTS
from pedphone_lib.data import DatasetWriter, make_record
from pedphone_lib.pose import stage
from pedphone_lib.pose.settings import resolve_settings

from test_pose import stick_figures

torch.set_num_threads(1)


def _write(root, name, kind, n, seed):
    imgs, joints, boxes = stick_figures(n, seed=seed)
    with DatasetWriter(root / name, kind=kind) as w:
        if kind == "sequences":
            w.add_sequence("q0", 30, "test")
        for i in range(n):
            w.add(make_record(id=f"{name}{i}", image=f"images/{i}.jpg", image_size=(160, 120), box=boxes[i],
                              joints=joints[i], joint_vis=[2] * 8, hands=joints[i][[4, 7]], hand_vis=[2, 2],
                              objects=["none", "none"], activity=0, gaze_target=None, viewpoint=0.0,
                              split="test" if i % 3 == 0 else "train",
                              sequence="q0" if kind == "sequences" else None,
                              frame=i if kind == "sequences" else None), imgs[i])


@pytest.fixture()
def data_root(tmp_path, monkeypatch):
    monkeypatch.setenv("PEDPHONE_DATA", str(tmp_path))
    root = paths.dataset_dir("smoke", 0)
    _write(root, "pose_pretrain", "singles", 12, 1)
    _write(root, "singles", "singles", 12, 2)
    _write(root, "sequences", "sequences", 5, 3)
    return tmp_path


def test_checkpoints_are_reused_or_retrained_and_estimates_written(data_root):
    st = resolve_settings("smoke", batch_size=4, pretrain=dict(epochs=1, min_iters=2),
                          finetune=dict(epochs=1, min_iters=2))
    logs = []
    pre = stage.pretrain("smoke", 0, settings=st, progress=False, device="cpu", log=logs.append)
    ck = stage.stage_dir("smoke", 0) / "cpm_pretrained.pt"
    assert ck.is_file() and pre.key
    mtime = ck.stat().st_mtime_ns
    pre2 = stage.pretrain("smoke", 0, settings=st, progress=False, device="cpu", log=logs.append)
    assert "reusing" in logs[-1] and ck.stat().st_mtime_ns == mtime and pre2.key == pre.key
    st2 = resolve_settings(st, pretrain=dict(lr=1e-3))
    pre3 = stage.pretrain("smoke", 0, settings=st2, progress=False, device="cpu", log=logs.append)
    assert any("changed" in m for m in logs) and pre3.key != pre.key
    fin = stage.finetune("smoke", 0, pre=pre3, settings=st2, progress=False, device="cpu", log=logs.append)
    files = stage.write_estimates("smoke", 0, fin, pre3, log=logs.append)
    s = stage.load_estimates("smoke", 0, "singles")
    q = stage.load_estimates("smoke", 0, "sequences")
    hh, wh = fin.heatmap_size
    assert s["ids"].shape == (12,) and s["joints"].shape == (12, N_JOINTS, 2)
    assert s["heatmaps"].shape == (12, N_JOINTS, hh, wh) and s["heatmaps"].dtype == np.float16
    assert s["crop_affine"].shape == (12, 2, 3) and s["scores"].shape == (12, N_JOINTS)
    assert s["joints_pretrained"].shape == (12, N_JOINTS, 2)
    assert not np.allclose(s["joints"], s["joints_pretrained"])
    assert q["joints"].shape == (5, N_JOINTS, 2) and list(q["frame"]) == list(range(5))
    # unchanged models and data: the files are kept as they are
    mt = files["singles"].stat().st_mtime_ns
    stage.write_estimates("smoke", 0, fin, pre3, log=logs.append)
    assert files["singles"].stat().st_mtime_ns == mt


def test_missing_inputs_name_the_notebook(data_root):
    with pytest.raises(paths.MissingStageOutput, match="01_pose_finetuning"):
        stage.load_estimates("smoke", 0, "sequences")
    with pytest.raises(paths.MissingStageOutput, match="01_pose_finetuning"):
        stage.finetune("smoke", 0, settings="smoke", progress=False)
