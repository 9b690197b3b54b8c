"""Gaze pathway (paper IV-C): network shapes, head crops, targets, bad input, training."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from pedphone_lib.data.schema import DatasetWriter, load_dataset, make_record
from pedphone_lib.gaze import features as gf
from pedphone_lib.gaze import heads as gh
from pedphone_lib.gaze import train as gt
from pedphone_lib.gaze.network import GRID, N_CELLS, GazeNet, maps_from_logits

@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tiny networks run faster on one thread than on a shared pair."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


TINY = dict(gt.SETTINGS["smoke"], batchnorm=False, crop_px=16, width=4, fc=(32, 16), dropout=0.0, epochs=3,
            batch_size=8, views=2)


def _joints(head, neck, n=1):
    j = np.full((n, 8, 2), np.nan)
    j[:, 0], j[:, 1] = head, neck
    return j


# ------------------------------------------------------------------------------ network
def test_network_layers_and_shapes():
    net = GazeNet(crop_px=32, width=8, fc=(64, 32))
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    fcs = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    assert len(convs) == 5 and len(fcs) == 3
    assert fcs[0].in_features == 2 * 8 * 4 * 4 + N_CELLS  # conv features + head position
    x, h = torch.randn(5, 3, 32, 32), torch.zeros(5, N_CELLS)
    h[:, 7] = 1
    logits = net(x, h)
    assert logits.shape == (5, N_CELLS)
    maps = maps_from_logits(logits)
    assert maps.shape == (5, GRID, GRID)
    assert torch.allclose(maps.sum((1, 2)), torch.ones(5), atol=1e-5)
    with pytest.raises(ValueError, match="crops must be"):
        net(torch.randn(5, 3, 24, 24), h)
    with pytest.raises(ValueError, match="head_pos"):
        net(x, h[:, :10])
    with pytest.raises(ValueError, match="multiple of 8"):
        GazeNet(crop_px=30)


def test_head_position_changes_output():
    torch.manual_seed(0)
    net = GazeNet(crop_px=16, width=4, fc=(32, 16)).eval()
    x = torch.randn(1, 3, 16, 16)
    a, b = torch.zeros(1, N_CELLS), torch.zeros(1, N_CELLS)
    a[0, 0], b[0, 168] = 1, 1
    assert not torch.allclose(net(x, a), net(x, b))


# ---------------------------------------------------------------------------- geometry
def test_frame_cells_and_flip():
    frames = gh.gaze_frames([[10, 20, 40, 100]], frame_scale=1.0)
    np.testing.assert_allclose(frames, [[-20, 20, 100]])
    uv = gh.to_frame_uv([[30, 70]], frames)  # box centre -> frame centre
    np.testing.assert_allclose(uv, [[0.5, 0.5]])
    assert gh.cell_index(gh.uv_to_cell(uv))[0] == 6 * GRID + 6
    # outside the frame clamps onto the border; NaN gives -1
    cells = gh.uv_to_cell([[-3.0, 0.5], [2.0, 1.0], [np.nan, 0.1]])
    assert cells.tolist() == [[0, 6], [12, 12], [-1, -1]]
    assert gh.cell_index(cells)[2] == -1
    c = torch.tensor([0, 12, 13 * 5 + 3])
    assert gt._flip_cells(c).tolist() == [12, 0, 13 * 5 + 9]
    assert gh.one_hot([-1, 3]).sum(1).tolist() == [0.0, 1.0]


def test_target_maps():
    m = gh.target_maps([[0.5, 0.5], [-1.0, 0.0], [0.99, 0.2]], sigma=1.0).reshape(-1, GRID, GRID)
    np.testing.assert_allclose(m.sum((1, 2)), 1, atol=1e-5)
    peaks = gt.peak_cells(m)
    assert peaks.tolist() == [[6, 6], [0, 0], [12, 2]]
    hard = gh.target_maps([[0.5, 0.5]], sigma=0).reshape(GRID, GRID)
    assert hard[6, 6] == 1 and hard.sum() == 1
    with pytest.raises(ValueError, match="gaze target 0"):
        gh.target_maps([[np.nan, 0.5]])


def test_crop_matches_image_inside_and_pads_at_borders():
    img = np.arange(60 * 80 * 3, dtype=np.int64).reshape(60, 80, 3) % 251
    img = img.astype(np.uint8)
    # unit scale, centre on a pixel corner: the crop is an exact slice
    c = gh.crop_square(img, (40.0, 30.0), 16, 16)
    np.testing.assert_array_equal(c, img[22:38, 32:48])
    # at the top-left corner a quarter of the crop lies inside, the rest is grey padding
    c = gh.crop_square(img, (0.0, 0.0), 16, 16)
    np.testing.assert_array_equal(c[8:, 8:], img[:8, :8])
    assert (c[:7, :7] == gh.PAD_VALUE).all()
    # a large downscale stays finite and shaped
    big = gh.crop_square(img, (79.0, 59.0), 200, 16)
    assert big.shape == (16, 16, 3) and big.dtype == np.uint8


def test_head_boxes_sizes_fallback_and_validity():
    boxes = np.array([[0, 0, 40, 100]] * 4, float)
    j = np.full((4, 8, 2), np.nan)
    j[0, :2] = [[20, 10], [20, 20]]          # head-neck 10 px -> side 2.0 * 10
    j[1, :2] = [[20, 10], [np.nan, np.nan]]  # neck missing -> fallback 0.16 h
    j[2, :2] = [[20, 10], [20, 10]]          # coincident -> fallback
    j[3, :2] = [[-5, 10], [20, 20]]          # head outside the image -> invalid
    g = gh.HeadGeometry()
    centres, sides, valid = gh.head_boxes(j, boxes, [[50, 120]] * 4, g)
    np.testing.assert_allclose(sides[:3], [20.0, 16.0, 16.0])
    assert valid.tolist() == [True, True, True, False]
    assert np.isnan(centres[3]).all()
    # a wild neck estimate is clamped to max_frac * h
    j[0, 1] = [20, 400]
    _, sides, _ = gh.head_boxes(j[:1], boxes[:1], [[50, 120]], g)
    assert sides[0] == pytest.approx(g.max_frac * 100)


def test_bad_boxes_and_images_are_named():
    img = np.zeros((20, 20, 3), np.uint8)
    with pytest.raises(ValueError, match="box 1"):
        gh.crop_heads([img, img], _joints([5, 5], [5, 8], 2), [[0, 0, 10, 10], [0, 0, 0, 10]])
    with pytest.raises(ValueError, match="image 0"):
        gh.crop_heads([np.zeros((20, 20), np.uint8)], _joints([5, 5], [5, 8]), [[0, 0, 10, 10]])
    with pytest.raises(ValueError, match="joints"):
        gh.crop_heads([img], np.zeros((1, 8)), [[0, 0, 10, 10]])


# ------------------------------------------------------------------------- bad input
def _extractor(crop_px=16):
    torch.manual_seed(0)
    net = GazeNet(crop_px=crop_px, width=4, fc=(32, 16))
    return gf.GazeFeatureExtractor(net, gh.HeadGeometry(crop_px=crop_px), device="cpu")


def test_missing_head_gives_uniform_map_and_flag():
    ex = _extractor()
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (80, 60, 3), dtype=np.uint8)
    j = np.full((3, 8, 2), np.nan)
    j[0, :2] = [[30, 12], [30, 22]]
    j[1, :2] = [[np.nan, np.nan], [30, 22]]   # head missing
    j[2, :2] = [[30, 200], [30, 22]]          # head below the image
    f, valid = ex.transform_with_flags([img] * 3, j, [[10, 5, 40, 70]] * 3)
    assert f.shape == (3, N_CELLS) and f.dtype == np.float32
    assert np.isfinite(f).all()
    assert valid.tolist() == [True, False, False]
    np.testing.assert_allclose(f[1:], 1.0 / N_CELLS)
    np.testing.assert_allclose(f.sum(1), 1, atol=1e-5)
    assert ex.maps([img], j[:1], [[10, 5, 40, 70]]).shape == (1, GRID, GRID)
    assert ex.transform([], np.zeros((0, 8, 2)), np.zeros((0, 4))).shape == (0, N_CELLS)


def test_head_at_image_border_is_cropped_not_crashing():
    ex = _extractor()
    img = np.full((50, 50, 3), 200, np.uint8)
    j = _joints([0.0, 0.0], [0.0, 8.0])
    f, valid = ex.transform_with_flags([img], j, [[0, 0, 20, 50]])
    assert valid[0] and np.isfinite(f).all()


def test_cosine_similarity_zero_norm_and_nan():
    a = np.array([[1.0, 0, 0], [0, 0, 0], [2.0, 2.0, 0]])
    s = gf.cosine_similarity(a)
    assert np.isfinite(s).all()
    assert s[1].tolist() == [0.0, 0.0, 0.0] and s[0, 0] == pytest.approx(1.0)
    assert s[0, 2] == pytest.approx(1 / np.sqrt(2))
    with pytest.raises(ValueError, match="row 1"):
        gf.cosine_similarity(np.array([[1.0, 0], [np.nan, 1]]))


def test_separation_and_nearest_centroid():
    rng = np.random.default_rng(0)
    a = np.abs(rng.normal([5, 0, 0], 0.5, (20, 3)))
    b = np.abs(rng.normal([0, 5, 0], 0.5, (20, 3)))
    f, y = np.vstack([a, b]), np.r_[np.ones(20), np.zeros(20)].astype(int)
    sep = gf.class_separation(f, y, positive=1)
    assert sep["within_positive"] > sep["between"] and sep["within_rest"] > sep["between"]
    nc = gf.nearest_centroid_accuracy(f[::2], y[::2], f[1::2], y[1::2])
    assert nc["accuracy"] == 1.0
    # shuffled labels carry no information
    sep0 = gf.class_separation(f, rng.permutation(y), positive=1)
    assert abs(sep0["within_positive"] - sep0["between"]) < abs(sep["within_positive"] - sep["between"])


# ------------------------------------------------------------------------- training
def _toy_examples(n=16, crop=16, seed=0):
    rng = np.random.default_rng(seed)
    return {"crops": rng.integers(0, 255, (n, crop, crop, 3), dtype=np.uint8),
            "head_cell": rng.integers(0, N_CELLS, n), "target_uv": rng.uniform(0, 1, (n, 2))}


def test_tiny_overfit_loss_falls():
    ex = _toy_examples()
    s = dict(TINY, fc=(64, 32), epochs=100, batch_size=16, lr=1e-2, weight_decay=0.0, flip=False, sigma=0)
    net, hist = gt.train_network(ex, s, seed=0, device="cpu", held_ex=None, progress=False)
    assert hist["train_loss"][0] > 4.5  # about log(169): chance
    assert hist["train_loss"][-1] < 0.3 * hist["train_loss"][0]
    maps = gt.predict_maps(net, ex["crops"], ex["head_cell"], "cpu")
    assert gt.gaze_accuracy(maps, ex["target_uv"])["within1"] >= 0.8


def test_training_is_deterministic():
    ex1, ex2 = _toy_examples(), _toy_examples()
    a, ha = gt.train_network(ex1, TINY, seed=3, device="cpu", progress=False)
    b, hb = gt.train_network(ex2, TINY, seed=3, device="cpu", progress=False)
    assert ha == hb
    for k, v in a.state_dict().items():
        assert torch.equal(v, b.state_dict()[k]), k


def _write_corpus(root, n=24, seed=0):
    """A tiny gaze corpus: a bright head disc with a dark 'nose' dot on the side it looks to,
    the gaze target far on that side at head height."""
    import cv2

    rng = np.random.default_rng(seed)
    with DatasetWriter(root, kind="singles", manifest={"seed": seed}) as w:
        for i in range(n):
            img = np.full((96, 96, 3), 60, np.uint8)
            cx, cy = 48 + rng.integers(-6, 7), 24
            side = 1 if i % 2 else -1
            cv2.circle(img, (int(cx), cy), 7, (230, 200, 170), -1)
            cv2.circle(img, (int(cx + 5 * side), cy), 2, (0, 0, 0), -1)
            j = np.full((8, 2), np.nan)
            vis = np.zeros(8, int)
            j[0], j[1], vis[:2] = (cx, cy), (cx, cy + 9), 2
            rec = make_record(id=f"g{i:03d}", image=f"images/g{i:03d}.png", image_size=(96, 96),
                              box=[cx - 15, 16, 30, 70], joints=j, joint_vis=vis,
                              hands=np.full((2, 2), np.nan), hand_vis=[0, 0], objects=["none", "none"],
                              activity=0, gaze_target=[float(cx + 40 * side), float(cy)], viewpoint=0.0,
                              split="train" if i < n - 6 else "test")
            w.add(rec, img)
    return load_dataset(root)


def test_train_gaze_end_to_end_checkpoint_reuse_and_extractor(tmp_path):
    ds = _write_corpus(tmp_path / "gaze")
    s = dict(TINY, epochs=4, batchnorm=True)
    ck = tmp_path / "gaze_net.pt"
    net, ckd, reused = gt.fit_or_load(ck, ds, s, seed=0, device="cpu", progress=False, log=lambda m: None)
    assert not reused and ck.is_file()
    assert ckd["held_index"] == list(range(18, 24))  # the corpus's own test split
    assert ckd["n_train_examples"] == 2 * 18          # two views per person
    net2, ckd2, reused2 = gt.fit_or_load(ck, ds, s, seed=0, device="cpu", progress=False, log=lambda m: None)
    assert reused2
    for k, v in net.state_dict().items():
        assert torch.equal(v, net2.state_dict()[k])
    # a changed setting retrains
    _, _, reused3 = gt.fit_or_load(ck, ds, dict(s, epochs=5), seed=0, device="cpu", progress=False, log=lambda m: None)
    assert not reused3
    ex = gf.GazeFeatureExtractor.load(ck, device="cpu")
    f, valid = ex.transform_dataset(ds, ds.joints, chunk=5)
    assert f.shape == (len(ds), N_CELLS) and valid.all() and np.isfinite(f).all()
    imgs = [ds.image(i) for i in range(3)]
    np.testing.assert_allclose(ex.transform(imgs, ds.joints[:3], ds.boxes[:3]), f[:3], atol=1e-6)


def test_corrupt_checkpoint_is_named(tmp_path):
    p = tmp_path / "gaze_net.pt"
    p.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="gaze_net.pt"):
        gf.GazeFeatureExtractor.load(p)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        gf.GazeFeatureExtractor.load(tmp_path / "missing.pt")


def test_features_do_not_depend_on_batching_and_repeat_exactly():
    ex = _extractor()
    rng = np.random.default_rng(1)
    imgs = [rng.integers(0, 255, (70, 50, 3), dtype=np.uint8) for _ in range(5)]
    j = np.full((5, 8, 2), np.nan)
    j[:, 0] = rng.uniform(15, 35, (5, 2))
    j[:, 1] = j[:, 0] + [0, 8]
    boxes = np.array([[5, 5, 40, 60]] * 5, float)
    a = ex.transform(imgs, j, boxes)
    np.testing.assert_array_equal(a, ex.transform(imgs, j, boxes))
    ex.batch_size = 2
    np.testing.assert_allclose(ex.transform(imgs, j, boxes), a, atol=1e-6)


def test_stage_features_names_a_missing_id(tmp_path):
    ds = _write_corpus(tmp_path / "gaze", n=8)
    ex = _extractor()
    est = {"ids": ds.ids[1:], "joints": ds.joints[1:]}
    with pytest.raises(KeyError, match="g000"):
        gf.stage_features(ex, ds, est, "01_pose/estimates_singles.npz", progress=False)
    art = gf.stage_features(ex, ds, {"ids": ds.ids[::-1], "joints": ds.joints[::-1]}, "est", progress=False)
    direct, _ = ex.transform_dataset(ds, ds.joints)
    np.testing.assert_allclose(art["features"], direct, atol=1e-6)
    assert art["ids"].tolist() == ds.ids.tolist() and art["valid"].all()


def test_fit_or_load_replaces_a_corrupt_checkpoint(tmp_path):
    ds = _write_corpus(tmp_path / "gaze", n=10)
    ck = tmp_path / "gaze_net.pt"
    ck.write_bytes(b"half-written")
    said = []
    _, ckd, reused = gt.fit_or_load(ck, ds, dict(TINY, epochs=1), seed=0, device="cpu", progress=False,
                                    log=said.append)
    assert not reused and any("unreadable" in m for m in said)
    assert gt.load_checkpoint(ck)["key"] == ckd["key"]
