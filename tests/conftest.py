import pytest

# Tests never write into the repository's data/ or reports/.
@pytest.fixture
def isolated_dirs(tmp_path, monkeypatch):
    data, reports = tmp_path / "data", tmp_path / "reports"
    monkeypatch.setenv("PEDPHONE_DATA", str(data))
    monkeypatch.setenv("PEDPHONE_REPORTS", str(reports))
    return data, reports


@pytest.fixture(scope="session")
def scene(tmp_path_factory):
    from pedphone_lib.data.scene import generate_scene

    return generate_scene("smoke", 5, tmp_path_factory.mktemp("scene") / "S", n_frames=4, n_people=3, progress=False)


@pytest.fixture(scope="session")
def bundle(tmp_path_factory):
    """A bundle fitted on 36 drawn pedestrians, starting from untrained pose and gaze networks
    (what is tested is the plumbing: the same code path as with trained networks)."""
    from pedphone_lib.data.synthetic import generate_all
    from pedphone_lib.gaze.heads import HeadGeometry
    from pedphone_lib.gaze.network import GazeNet
    from pedphone_lib.gaze.train import save_checkpoint
    from pedphone_lib.apply import PedestrianActivityModel
    from pedphone_lib.pose import PoseEstimator
    from pedphone_lib.realphoto import pipeline as realphoto_pipeline

    root = tmp_path_factory.mktemp("bundle")
    import torch

    torch.manual_seed(0)
    pose = PoseEstimator(settings="smoke", device="cpu").save(root / "pose.pt")
    net = GazeNet(crop_px=32, width=8, fc=(32, 16))
    gaze = save_checkpoint(root / "gaze.pt", net, {"geometry": HeadGeometry(crop_px=32).to_dict(), "data_hash": "",
                                                   "history": {}, "train_index": [], "held_index": [],
                                                   "n_train_examples": 0}, {}, 0, "untrained")
    data = generate_all("smoke", seed=4, out=root / "D", workers=1, settings={"n_singles": 36}, progress=False,
                        corpora=("singles",))
    mp = pytest.MonkeyPatch()
    mp.setattr(realphoto_pipeline, "upstream_files", lambda profile=None, seed=0: ("smoke", seed, pose, gaze))
    try:
        model = PedestrianActivityModel(profile="smoke", seed=0, device="cpu", log=lambda *a: None, K=5,
                                        finetune_pose=False).fit(f"pedphone:{data / 'singles'}")
        model.save(root / "M")
    finally:
        mp.undo()
    return {"model": model, "path": root / "M", "data": data / "singles", "root": root}
