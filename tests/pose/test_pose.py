"""Pose stage: geometry, targets and decoding, augmentation, the CPM, a tiny overfit run."""
import cv2
import numpy as np
import pytest
import torch

from pedphone_lib.constants import EDGE_FLIP_PAIRS, FLIP_PAIRS, N_JOINTS, SKELETON_EDGES
from pedphone_lib.metrics import pck
from pedphone_lib.pose import CPM, PoseEstimator, cpm_loss, decode_peaks, heatmap_lookup, render_targets, train_cpm
from pedphone_lib.pose.augment import (DEFAULT_AUG, augment_batch, colour_jitter, context_crop, flip_heatmaps,
                                       flip_joints)
from pedphone_lib.pose.heatmaps import (apply_affine, box_to_crop, compose, crop_to_heatmap, gaussian_maps, limb_maps,
                                         heatmap_to_image, invert)
from pedphone_lib.pose.stage import _key
from pedphone_lib.pose.crops import crop_all
from pedphone_lib.pose.settings import resolve_settings

torch.set_num_threads(1)  # small tensors: one thread is faster on a busy 2-core machine


def stick_figures(n, seed=0, size=(120, 160)):
    """n RGB images (H=120, W=160) of coloured stick people with their joints and boxes."""
    rng = np.random.default_rng(seed)
    h, w = size
    imgs, joints, boxes = [], [], []
    for _ in range(n):
        img = rng.integers(60, 120, (h, w, 3), dtype=np.uint8)
        bh = rng.uniform(70, 100)
        cx, top = rng.uniform(60, 100), rng.uniform(5, h - bh - 5)
        s = bh / 100.0
        neck = np.array([cx, top + 22 * s])
        head = neck + [rng.uniform(-3, 3) * s, -14 * s]
        rs, ls = neck + [-12 * s, 4 * s], neck + [12 * s, 4 * s]
        re = rs + rng.uniform(-14, 14, 2) * s + [0, 16 * s]
        le = ls + rng.uniform(-14, 14, 2) * s + [0, 16 * s]
        rw = re + rng.uniform(-16, 16, 2) * s + [0, 6 * s]
        lw = le + rng.uniform(-16, 16, 2) * s + [0, 6 * s]
        j = np.array([head, neck, rs, re, rw, ls, le, lw])
        col = {0: (240, 220, 180), 1: (240, 220, 180), 2: (220, 40, 40), 3: (220, 40, 40), 4: (220, 40, 40),
               5: (40, 80, 230), 6: (40, 80, 230), 7: (40, 80, 230)}
        hip = neck + [0, 40 * s]
        cv2.line(img, tuple(np.int32(neck)), tuple(np.int32(hip)), (200, 200, 60), max(1, int(5 * s)))
        for a, b in SKELETON_EDGES:
            cv2.line(img, tuple(np.int32(j[a])), tuple(np.int32(j[b])), col[b], max(1, int(4 * s)))
        cv2.circle(img, tuple(np.int32(head)), max(2, int(8 * s)), (240, 220, 180), -1)
        imgs.append(img)
        joints.append(j)
        x0 = min(j[:, 0].min(), cx - 15 * s) - 4
        boxes.append([x0, top, max(j[:, 0].max(), cx + 15 * s) + 4 - x0, bh])
    return imgs, np.array(joints), np.array(boxes)


# ------------------------------------------------------------------------ heatmaps
@pytest.mark.parametrize("sigma", [1.0, 1.5, 2.0])
def test_render_decode_round_trip_is_subpixel(sigma):
    rng = np.random.default_rng(1)
    pts = rng.uniform([2, 2], [14, 22], (50, N_JOINTS, 2))
    t, wts = render_targets(pts, (24, 16), sigma)
    assert t.shape == (50, N_JOINTS + 1, 24, 16) and wts.shape == (50, N_JOINTS + 1)
    dec, score = decode_peaks(t[:, :N_JOINTS])
    assert np.abs(dec - pts).max() < 1e-3
    assert np.all(score > 0.6)
    # background is one minus the strongest joint
    np.testing.assert_allclose(t[:, -1], 1 - t[:, :-1].max(axis=1), atol=1e-6)


def test_limb_maps_peak_on_the_segment_and_skip_missing_ends():
    pts = np.full((2, N_JOINTS, 2), np.nan)
    pts[:, 3] = [2.0, 4.0]      # r_elbow
    pts[:, 4] = [2.0, 12.0]     # r_wrist: a vertical forearm at x = 2, y = 4 .. 12
    pts[1, 4] = np.nan
    maps, lab = limb_maps(pts, (16, 8), sigma=1.0)
    e = SKELETON_EDGES.index((3, 4))
    assert maps.shape == (2, len(SKELETON_EDGES), 16, 8) and lab.shape == (2, len(SKELETON_EDGES))
    assert lab[0, e] and not lab[1, e] and not lab[0, 0]
    np.testing.assert_allclose(maps[0, e, 4:13, 2], 1.0, atol=1e-6)   # on the segment
    assert maps[0, e, 8, 4] == pytest.approx(np.exp(-2.0), rel=1e-5)   # 2 px beside it
    assert maps[0, e, 15, 2] == pytest.approx(np.exp(-4.5), rel=1e-5)  # 3 px past the wrist
    assert not maps[1].any() and not maps[0, 0].any()
    t, w = render_targets(pts, (16, 8), 2.0, limb_sigma=1.0)
    assert t.shape == (2, N_JOINTS + 1 + len(SKELETON_EDGES), 16, 8)
    np.testing.assert_array_equal(w[:, N_JOINTS + 1:], lab)
    # a mirror image swaps the right and left limbs with the joints
    full = np.random.default_rng(2).random((1, N_JOINTS + 1 + len(SKELETON_EDGES), 6, 4))
    f = flip_heatmaps(full)
    a, b = EDGE_FLIP_PAIRS[2]
    np.testing.assert_array_equal(f[:, N_JOINTS + 1 + a], full[:, N_JOINTS + 1 + b, :, ::-1])
    np.testing.assert_array_equal(flip_heatmaps(f), full)


def test_missing_joints_get_zero_weight_and_empty_maps():
    pts = np.full((1, N_JOINTS, 2), 5.0)
    pts[0, 3] = np.nan
    t, w = render_targets(pts, (12, 8), 1.0)
    assert w[0, 3] == 0 and w[0, 2] == 1 and w[0, -1] == 1
    assert t[0, 3].max() == 0


def test_image_to_heatmap_and_back_is_identity():
    a = compose(crop_to_heatmap(4), box_to_crop([30, 40, 50, 120], (96, 48), pad=1.15, rotation_deg=10))
    pts = np.random.default_rng(2).uniform(30, 150, (3, N_JOINTS, 2))
    back = heatmap_to_image(apply_affine(np.stack([a] * 3), pts), np.stack([a] * 3))
    np.testing.assert_allclose(back, pts, atol=1e-9)
    np.testing.assert_allclose(compose(a, invert(a)), [[1, 0, 0], [0, 1, 0]], atol=1e-12)


def test_heatmap_lookup_bilinear_and_zero_outside():
    hh, wh = 24, 12
    yy, xx = np.mgrid[0:hh, 0:wh].astype(float)
    maps = np.stack([0.01 * (j + 1) * xx + 0.02 * yy + 0.1 * j for j in range(N_JOINTS)])
    aff = np.array([[0.5, 0.0, -3.0], [0.0, 0.5, -1.0]])  # image -> heatmap
    rng = np.random.default_rng(3)
    hm_pts = rng.uniform([0, 0], [wh - 1, hh - 1], (5, N_JOINTS, 2))
    img_pts = apply_affine(invert(aff), hm_pts)
    v = heatmap_lookup(maps, aff, img_pts)
    expect = np.array([[0.01 * (j + 1) * p[j, 0] + 0.02 * p[j, 1] + 0.1 * j for j in range(N_JOINTS)]
                       for p in hm_pts])
    assert v.shape == (5, N_JOINTS)
    np.testing.assert_allclose(v, expect, atol=1e-9)
    # exactly on grid points it returns the stored values; off the map and NaN give 0
    on_grid = apply_affine(invert(aff), np.tile([[3.0, 7.0]], (1, N_JOINTS, 1)))
    np.testing.assert_allclose(heatmap_lookup(maps, aff, on_grid)[0], maps[:, 7, 3])
    out = img_pts.copy()
    out[0, 0] = apply_affine(invert(aff), np.array([-0.5, 3.0]))
    out[0, 1] = apply_affine(invert(aff), np.array([3.0, hh - 0.9]))
    out[0, 2] = np.nan
    v2 = heatmap_lookup(maps, aff, out)
    assert v2[0, 0] == 0 and v2[0, 1] == 0 and v2[0, 2] == 0
    np.testing.assert_allclose(v2[1:], v[1:])
    with pytest.raises(ValueError, match="points"):
        heatmap_lookup(maps, aff, np.zeros((3, 5, 2)))


# ------------------------------------------------------------------- augmentation
def test_context_crop_affine_maps_image_points_onto_crop_pixels():
    img = np.zeros((300, 400, 3), np.uint8)
    p = np.array([210.3, 140.7])
    blob = gaussian_maps(p[None, None], (300, 400), 6.0)[0, 0]
    img[:] = (blob[..., None] * 255).astype(np.uint8)
    for box in ([150, 60, 120, 200], [190, 110, 40, 70]):  # shrinking and enlarging
        crop, a = context_crop(img, box, (96, 48), pad=1.15, margin=(24, 12))
        assert crop.shape == (144, 72, 3)
        q = apply_affine(a, p)
        peak, _ = decode_peaks(crop[..., 0].astype(float))
        assert np.linalg.norm(peak - q) < 0.6
    with pytest.raises(ValueError, match="positive"):
        context_crop(img, [0, 0, 0, 10], (96, 48), 1.15)


def test_flip_augmentation_mirrors_and_swaps_left_right():
    hc, wc = 80, 48
    crop = np.zeros((1, hc, wc, 3), np.uint8)
    joints = np.array([[[24, 10], [24, 20], [14, 24], [10, 36], [8, 50], [34, 24], [37, 36], [38, 50]]], float)
    for j, (x, y) in enumerate(joints[0]):
        crop[0, int(y), int(x)] = (30 * (j + 1), 0, 0)
    aug = dict(scale=(1.0, 1.0), rotation=0.0, shift=0.0, flip=1.0, brightness=0, contrast=0, saturation=0,
               hue_gain=0, gray=0, blur=0, noise=0)
    out, pts, _ = augment_batch(crop, joints, (64, 32), (8, 8), np.random.default_rng(0), aug)
    swap = list(range(N_JOINTS))
    for r, l in FLIP_PAIRS:
        swap[r], swap[l] = l, r
    for j in range(N_JOINTS):
        src = swap[j]  # the flipped person's joint j is the original's mirror joint
        assert pts[0, j, 0] == pytest.approx(31 - (joints[0, src, 0] - 8))
        assert pts[0, j, 1] == pytest.approx(joints[0, src, 1] - 8)
        x, y = np.int32(np.round(pts[0, j]))
        assert out[0, y, x, 0] == 30 * (src + 1)
    # the helpers agree with each other
    f = flip_joints(joints, wc)
    np.testing.assert_allclose(flip_joints(f, wc), joints)
    assert f[0, 2, 0] == pytest.approx(wc - 1 - joints[0, 5, 0])
    m = np.random.default_rng(1).random((2, N_JOINTS + 1, 6, 4))
    fm = flip_heatmaps(m)
    np.testing.assert_array_equal(fm[:, 2], m[:, 5, :, ::-1])
    np.testing.assert_array_equal(flip_heatmaps(fm), m)


def test_no_augmentation_is_an_exact_centre_crop():
    rng = np.random.default_rng(0)
    crop = rng.integers(0, 255, (2, 80, 48, 3), dtype=np.uint8)
    j = rng.uniform(10, 40, (2, N_JOINTS, 2))
    out, pts, _ = augment_batch(crop, j, (64, 32), (8, 8), rng, None)
    np.testing.assert_array_equal(out, crop[:, 8:72, 8:40])
    np.testing.assert_allclose(pts, j - 8)


def test_erase_augmentation_covers_one_rectangle_with_another_crops_pixels():
    still = dict(scale=(1.0, 1.0), rotation=0.0, shift=0.0, flip=0.0, brightness=0, contrast=0, saturation=0,
                 hue_gain=0, gray=0, blur=0, noise=0)
    crop = np.stack([np.full((80, 48, 3), 20 * (i + 1), np.uint8) for i in range(4)])  # one flat colour per crop
    j = np.random.default_rng(0).uniform(10, 40, (4, N_JOINTS, 2))
    plain, pts0, w0 = augment_batch(crop, j, (64, 32), (8, 8), np.random.default_rng(5), still)
    out, pts, w = augment_batch(crop, j, (64, 32), (8, 8), np.random.default_rng(5), dict(still, erase=1.0))
    np.testing.assert_array_equal(pts, pts0)      # geometry and supervision unchanged
    np.testing.assert_array_equal(w, w0)
    for i in range(4):
        changed = (out[i] != plain[i]).any(-1)
        ys, xs = np.nonzero(changed)
        assert len(ys), "erase = 1 must cover part of every crop"
        box = changed[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
        assert box.all()                           # one solid rectangle
        h, w_ = box.shape
        assert int(0.15 * 64) <= h <= int(0.4 * 64) and int(0.15 * 32) <= w_ <= int(0.4 * 32)
        donor = out[i][changed][0]
        assert donor[0] != plain[i][0, 0, 0] and donor[0] in {20, 40, 60, 80}  # another crop's colour
    # erase = 0 draws nothing more: the same random stream as without the key
    a, _, _ = augment_batch(crop, j, (64, 32), (8, 8), np.random.default_rng(9), dict(DEFAULT_AUG))
    b, _, _ = augment_batch(crop, j, (64, 32), (8, 8), np.random.default_rng(9), dict(DEFAULT_AUG, erase=0.0))
    np.testing.assert_array_equal(a, b)


def test_colour_jitter_equals_its_steps_applied_one_after_the_other():
    # the folded 3x4 colour matrix must give what the four colour steps give in sequence
    aug = dict(saturation=0.4, gray=0.3, hue_gain=0.1, contrast=0.3, brightness=0.3, blur=0.0, noise=0.0)
    x = np.random.default_rng(3).integers(0, 256, (6, 20, 10, 3), dtype=np.uint8)
    out = colour_jitter(x, np.random.default_rng(7), aug)
    r = np.random.default_rng(7)
    n = len(x)
    sat = 1.0 + r.uniform(-0.4, 0.4, n)
    sat = np.where(r.random(n) < 0.3, 0.0, sat)[:, None, None, None]
    gains = 1.0 + r.uniform(-0.1, 0.1, (n, 3))[:, None, None, :]
    con = 1.0 + r.uniform(-0.3, 0.3, n)[:, None, None, None]
    bri = 1.0 + r.uniform(-0.3, 0.3, n)[:, None, None, None]
    b = x.astype(np.float64)
    grey = b.mean(axis=3, keepdims=True)
    b = (grey + (b - grey) * sat) * gains
    m = b.mean(axis=(1, 2, 3), keepdims=True)
    ref = ((b - m) * con + m) * bri
    assert np.abs(out.astype(float) - np.clip(ref, 0, 255)).max() <= 1.0
    assert not np.array_equal(out, x)


# -------------------------------------------------------------------------- model
@pytest.mark.parametrize("stages", [1, 2, 3, 4])
def test_cpm_outputs_one_belief_stack_per_stage(stages):
    m = CPM(input_size=(64, 32), stages=stages, width=8, feat=16, stage_width=16)
    out = m(torch.zeros(2, 3, 64, 32))
    assert len(out) == stages
    assert all(o.shape == (2, N_JOINTS + 1, 16, 8) for o in out)
    with pytest.raises(ValueError, match="crops of size"):
        m(torch.zeros(1, 3, 32, 32))


def test_global_context_adds_a_facing_output():
    m = CPM(input_size=(32, 16), stages=2, width=8, feat=16, stage_width=16, context=4)
    maps, view = m.forward_all(torch.zeros(3, 3, 32, 16))
    assert len(maps) == 2 and view.shape == (3, 2)
    assert CPM(input_size=(32, 16), stages=2, width=8, feat=16, stage_width=16).forward_all(
        torch.zeros(1, 3, 32, 16))[1] is None


def test_mean_max_context_reads_a_small_strong_feature_the_mean_dilutes():
    m = CPM(input_size=(32, 16), stages=2, width=8, feat=16, stage_width=16, context=4, pool="meanmax")
    maps, view = m.forward_all(torch.zeros(2, 3, 32, 16))
    assert len(maps) == 2 and view.shape == (2, 2) and m.config["pool"] == "meanmax"
    assert m.ctx[0].in_features == 32
    # a checkpoint config rebuilds the same network; an unknown pooling is refused
    assert CPM(**m.config).ctx[0].in_features == 32
    with pytest.raises(ValueError, match="pool"):
        CPM(input_size=(32, 16), context=4, pool="median")


def test_facing_reads_the_context_head_as_a_yaw_in_degrees():
    imgs, joints, boxes = stick_figures(3, seed=1)
    st = resolve_settings("smoke")
    est = PoseEstimator(settings=st, device="cpu")
    yaw = est.facing(imgs, boxes)
    assert yaw.shape == (3,) and np.all((yaw >= 0) & (yaw < 360))
    from pedphone_lib.pose.cpm import normalise
    from pedphone_lib.pose.crops import crop_inputs

    crops, _ = crop_inputs(imgs, boxes, st)
    with torch.inference_mode():
        v = est.model.forward_all(normalise(torch.from_numpy(crops)))[1].numpy()
    assert np.allclose(yaw, np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 360, atol=1e-4)
    no_ctx = PoseEstimator(CPM(input_size=st["input_size"], width=8, feat=16, stage_width=16), settings=st,
                           device="cpu")
    assert np.isnan(no_ctx.facing(imgs, boxes)).all()


def test_pose_balance_weights_draw_rare_poses_more_often():
    from pedphone_lib.pose.train import PoseSamples, pose_balance_weights

    rng = np.random.default_rng(0)
    n = 120
    joints = np.tile(np.array([[10, 5], [10, 12], [6, 14], [5, 22], [5, 30], [14, 14], [15, 22], [15, 30]], float),
                     (n, 1, 1))
    joints += rng.normal(0, 0.3, joints.shape)
    rare = np.arange(n) < 12                       # 10 %: the right arm raised to the head
    joints[rare, 3] = [2, 10]
    joints[rare, 4] = [7, 4]
    s = PoseSamples(crops=np.zeros((n, 40, 20, 3), np.uint8), joints=joints, affines=np.zeros((n, 2, 3)),
                    ids=np.arange(n).astype(str))
    assert pose_balance_weights(s, 0.0) is None
    p = pose_balance_weights(s, 1.0, n_clusters=4)
    assert p.shape == (n,) and np.isclose(p.sum(), 1.0) and np.all(p > 0)
    # with power 1 every cluster is drawn equally often, so the raised arm gets >= 1/4
    assert p[rare].sum() >= 0.24, p[rare].sum()
    assert 0.1 < pose_balance_weights(s, 0.5, n_clusters=4)[rare].sum() < p[rare].sum()


def test_a_checkpoint_from_before_context_pool_loads_and_fine_tunes(tmp_path):
    imgs, joints, boxes = stick_figures(4, seed=2)
    st = resolve_settings("smoke", context_pool="mean")
    path = PoseEstimator(settings=st, device="cpu").save(tmp_path / "old.pt")
    ck = torch.load(path, weights_only=True)            # plain values only: no code can run
    del ck["settings"]["context_pool"]                 # as written before the setting existed
    torch.save(ck, path)
    est = PoseEstimator.load(path, device="cpu")
    assert est.settings["context_pool"] == "mean" and est.model.pool == "mean"
    model, hist = train_cpm(dict(images=imgs, boxes=boxes, joints=joints), est.settings, init=est, phase="finetune",
                            epochs=1, device="cpu", progress=False)
    assert model.pool == "mean" and len(hist["loss"]) >= 1


def test_a_checkpoint_holding_an_object_is_refused_without_running_it(tmp_path):
    """``torch.load(weights_only=True)``: a pickled object anywhere in the checkpoint (a
    payload whose unpickling would write a file) is refused, and the payload never runs."""
    from payloads import Payload

    Payload.marker = marker = tmp_path / "ran"
    path = PoseEstimator(settings="smoke", device="cpu").save(tmp_path / "ok.pt")
    ck = torch.load(path, weights_only=True)
    assert PoseEstimator.load(path, device="cpu").settings["input_size"] == ck["settings"]["input_size"]
    ck["history"] = {"loss": [1.0], "note": Payload()}
    torch.save(ck, tmp_path / "evil.pt")
    torch.save(Payload(), tmp_path / "whole.pt")
    for name in ("evil.pt", "whole.pt"):
        with pytest.raises(ValueError, match=f"{name} is unreadable or holds objects other than tensors"):
            PoseEstimator.load(tmp_path / name, device="cpu")
    assert not marker.exists()


def test_loss_supervises_every_stage_and_trims_outliers():
    t, w = render_targets(np.full((4, N_JOINTS, 2), 4.0), (8, 6), 1.0)
    t, w = torch.from_numpy(t), torch.from_numpy(w)
    good = t.clone()
    bad = t.clone()
    bad[0, 2] = 1.0   # one badly wrong joint map
    total, per = cpm_loss([bad, good, good], t, w)
    assert len(per) == 3 and per[0] > 0 and per[1] == 0 and total > 0
    trimmed, _ = cpm_loss([bad, good, good], t, w, mode="trimmed", trim=0.05)
    assert float(trimmed) == 0.0
    with pytest.raises(ValueError):
        cpm_loss([good], t, w, mode="l7")


def test_ohkm_loss_keeps_only_the_hardest_joints_of_each_crop():
    t, w = render_targets(np.full((2, N_JOINTS, 2), 4.0), (8, 6), 1.0)
    t, w = torch.from_numpy(t), torch.from_numpy(w)
    err = torch.zeros(2, N_JOINTS)
    err[0, [1, 4, 6]] = torch.tensor([0.1, 0.5, 0.3])   # crop 0: three wrong joints, two hardest kept
    err[1, 7] = 0.2                                    # crop 1: one wrong joint
    out = t + torch.cat([err, torch.zeros(2, 1)], 1)[:, :, None, None]   # a constant error per map
    plain, _ = cpm_loss([out], t, w)
    hard, _ = cpm_loss([out], t, w, mode="ohkm", hard_k=2)
    den = float(w.sum())
    assert float(plain) == pytest.approx(float((err ** 2).sum()) / den, rel=1e-5)
    # kept: 0.5 and 0.3 of crop 0, 0.2 and one zero-error joint of crop 1, each weighted J / k
    assert float(hard) == pytest.approx((0.25 + 0.09 + 0.04) * (N_JOINTS / 2) / den, rel=1e-5)
    x = out.clone().requires_grad_(True)
    cpm_loss([x], t, w, mode="ohkm", hard_k=2)[0].backward()
    g = x.grad.abs().sum(dim=(2, 3))
    assert float(g[0, 1]) == 0.0 and float(g[0, 4]) > 0 and float(g[0, 6]) > 0 and float(g[1, 7]) > 0
    # easy joints at weight 0.5: the mean of the mined and the plain loss
    half, _ = cpm_loss([out], t, w, mode="ohkm", hard_k=2, easy_weight=0.5)
    assert float(half) == pytest.approx(0.5 * (float(hard) + float(plain)), rel=1e-5)
    assert float(cpm_loss([out], t, w, mode="ohkm", hard_k=2, easy_weight=1.0)[0]) == pytest.approx(float(plain),
                                                                                                    rel=1e-5)
    with pytest.raises(ValueError, match="easy_weight"):
        cpm_loss([out], t, w, mode="ohkm", hard_k=2, easy_weight=1.5)
    # k >= J is the plain loss
    assert float(cpm_loss([out], t, w, mode="ohkm", hard_k=N_JOINTS)[0]) == pytest.approx(float(plain), rel=1e-6)


def test_tiny_overfit_run_lowers_loss_and_raises_pck():
    imgs, joints, boxes = stick_figures(8, seed=4)
    st = resolve_settings("smoke", aug=None, width=16, feat=32, stage_width=32, batch_size=8,
                          finetune=dict(epochs=1, min_iters=120, lr=4e-3))
    est0 = PoseEstimator(settings=st, device="cpu")
    torch.manual_seed(0)
    before = est0.predict(imgs, boxes)
    model, hist = train_cpm(dict(images=imgs, boxes=boxes, joints=joints), st, init=est0.model,
                            phase="finetune", device="cpu", progress=False)
    assert len(hist["loss"]) == 120
    first, last = np.mean(hist["loss"][:5]), np.mean(hist["loss"][-5:])
    assert last < 0.5 * first, (first, last)
    after = PoseEstimator(model, settings=st, device="cpu").predict(imgs, boxes)
    vis = np.full((8, N_JOINTS), 2)
    p0 = pck(before["joints"], joints, vis, boxes, 0.2).mean()
    p1 = pck(after["joints"], joints, vis, boxes, 0.2).mean()
    assert p1 > p0 + 0.2 and p1 >= 0.8, (p0, p1)


def test_estimator_predict_shapes_and_save_load(tmp_path):
    imgs, joints, boxes = stick_figures(3, seed=5)
    st = resolve_settings("smoke")
    est = PoseEstimator(settings=st, device="cpu")
    r = est.predict(imgs, boxes, all_stages=True)
    hh, wh = est.heatmap_size
    assert r["joints"].shape == (3, N_JOINTS, 2) and r["scores"].shape == (3, N_JOINTS)
    assert r["heatmaps"].shape == (3, N_JOINTS, hh, wh) and r["heatmaps"].dtype == np.float32
    assert r["crop_affine"].shape == (3, 2, 3)
    n_limbs = len(SKELETON_EDGES) if st["limb_sigma"] > 0 else 0
    assert r["stage_heatmaps"].shape == (3, st["stages"], N_JOINTS + 1 + n_limbs, hh, wh)
    # the joints are the decoded peaks mapped back through crop_affine, and lookup agrees
    pts, _ = decode_peaks(r["heatmaps"])
    np.testing.assert_allclose(apply_affine(r["crop_affine"], r["joints"]), pts, atol=1e-6)
    v = heatmap_lookup(r["heatmaps"][0], r["crop_affine"][0], r["joints"][:1])
    assert v.shape == (1, N_JOINTS) and np.all(v >= 0)
    est.key = "abc"
    est.save(tmp_path / "m.pt")
    est2 = PoseEstimator.load(tmp_path / "m.pt", device="cpu")
    assert est2.key == "abc"
    np.testing.assert_array_equal(est2.predict(imgs, boxes)["heatmaps"], r["heatmaps"])
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="bad.pt"):
        PoseEstimator.load(tmp_path / "bad.pt")


def test_crop_all_at_several_pads_equals_one_call_per_pad():
    imgs, _, boxes = stick_figures(3, seed=2)
    crops, aff = crop_all(imgs, boxes, (64, 32), [1.0, 1.3])
    assert crops.shape == (2, 3, 64, 32, 3) and aff.shape == (2, 3, 2, 3)
    for k, pad in enumerate((1.0, 1.3)):
        c1, a1 = crop_all(imgs, boxes, (64, 32), pad)
        np.testing.assert_array_equal(crops[k], c1)
        np.testing.assert_array_equal(aff[k], a1)


def test_multiscale_test_puts_each_framing_back_on_the_same_image_point():
    # a stand-in network that "sees" the one green dot of each crop and draws every joint's
    # map there: after warping each framing's maps into the pad framing and averaging, the
    # decoded joints must land on the dot's image position whatever the scales
    rng = np.random.default_rng(4)
    imgs, dots, boxes = [], [], []
    for _ in range(4):
        img = np.zeros((160, 120, 3), np.uint8)
        d = rng.uniform([45, 40], [75, 90])
        cv2.circle(img, (int(round(d[0] * 8)), int(round(d[1] * 8))), 10, (0, 255, 0), -1, shift=3)
        imgs.append(img)
        dots.append(d)
        boxes.append([30.0, 20.0, 60.0, 110.0])
    dots, boxes = np.array(dots), np.array(boxes)
    est = PoseEstimator(settings=resolve_settings("smoke"), device="cpu")
    hh, wh = est.heatmap_size
    to_hm = crop_to_heatmap(4)

    def seen(crops, batch_size, all_stages):
        out = []
        for c in crops:
            g = c[..., 1].astype(float) - c[..., 0]      # green: not the grey border fill
            ys, xs = np.nonzero(g > 0.5 * g.max())
            p = apply_affine(to_hm, np.array([[xs.mean(), ys.mean()]]))
            maps = gaussian_maps(np.repeat(p, N_JOINTS + 1, axis=0), (hh, wh), 1.5)
            out.append(maps)
        return np.stack(out).astype(np.float32)

    est._forward = seen
    single = est.predict(imgs, boxes)
    multi = est.predict(imgs, boxes, test_scales=(0.87, 1.0, 1.13))
    np.testing.assert_array_equal(multi["crop_affine"], single["crop_affine"])
    for r in (single, multi):
        err = np.linalg.norm(r["joints"] - dots[:, None, :], axis=-1)
        assert err.max() < 1.2, err.max()
    est.settings = dict(est.settings, test_scales=(0.9, 1.2))       # from the settings, without pad itself
    np.testing.assert_allclose(est.predict(imgs, boxes)["joints"], multi["joints"], atol=1.5)
    with pytest.raises(ValueError, match="test_scales"):
        est.predict(imgs, boxes, test_scales=(0.0,))


def test_checkpoint_key_changes_with_any_setting():
    st = resolve_settings("smoke")
    k = _key(st, "finetune", "data", 0, "init")
    assert k == _key(resolve_settings("smoke"), "finetune", "data", 0, "init")
    assert k != _key(resolve_settings("smoke", finetune=dict(epochs=7)), "finetune", "data", 0, "init")
    assert k != _key(resolve_settings("smoke", sigma=1.5), "finetune", "data", 0, "init")
    assert k != _key(st, "finetune", "data2", 0, "init")
    assert k != _key(st, "finetune", "data", 1, "init")
    assert k != _key(st, "finetune", "data", 0, "other-init")
