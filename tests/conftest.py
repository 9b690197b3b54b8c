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


@pytest.fixture
def mechanics_exercises(monkeypatch):
    """Hand-made exercises for the tests of the checks' and predictions' mechanics (a direction
    with a three-way choice, a timing with a relative band, a sequence parameter with a number
    prediction, a two-way choice, a seed), put in the catalogue for the test only: those tests
    do not change when the notebooks' exercises are redesigned."""
    from pedphone_lib import exercises
    from pedphone_lib.exercises.catalogue import NOT_LOWER, Exercise, Metric, Prediction

    made = (
        Exercise("00.seed", "00", "Set `seed = 1`.", {"seed": 1}, {"seed": 0},
                 Metric("fig2_activity_counts", {"split": "test"}, "phone_call", tol=8), "the same counts",
                 predict=Prediction("the number of phone calls in the test split", kind="number")),
        Exercise("05.folds", "05", "Set `n_folds = 2`.", {"n_folds": 2}, {"n_folds": 5},
                 Metric("k_sweep", {"K": 100, "method": "fusion"}, "overall", tol=0.05),
                 "fusion at K = 100 stays within a few hundredths",
                 predict=Prediction("fusion's overall accuracy at K = 100", "about the same")),
        Exercise("05.K_wide", "05", "Set `K_values = (25, 400)`.", {"K_values": [25, 400]},
                 {"K_values": [25, 50, 100, 200]}, Metric("k_sweep", {"method": "map"}, "overall", tol=0.05, last=True),
                 "MAP at K = 400 lands on the share of 'none'",
                 predict=Prediction("MAP's overall accuracy at K = 400", kind="number")),
        Exercise("06.threads", "06", "Set `threads = None`.", {"threads": None}, {"threads": 1},
                 Metric("timing_ms_per_pedestrian", {"part": "total"}, "single_ms", rel=2.5),
                 "the time per pedestrian changes by well under the factor of two",
                 predict=Prediction("the time per pedestrian", "about the same")),
        Exercise("11.twoway", "11", "Set `budget = 1`.", {"budget": 1}, {"budget": 3},
                 Metric("apply_scene_tracks", {"pedestrian": "all"}, "accuracy where found", tol=0.08),
                 "the per-frame accuracy of the found pedestrians does not fall",
                 predict=Prediction("the per-frame accuracy of the pedestrians found", "not lower", options=NOT_LOWER)),
    )
    for ex in made:
        monkeypatch.setitem(exercises.EXERCISES, ex.key, ex)
    return made
