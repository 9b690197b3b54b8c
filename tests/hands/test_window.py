"""Hand localization (eq. 1), hand windows, clipping and patch crops."""
import numpy as np
import pytest

from pedphone_lib.hands.window import (box_iou, crop_patches, hand_centres, hand_windows,
                                       points_in_windows, wrist_centres)


def _joints(r_elbow, r_wrist, l_elbow, l_wrist):
    j = np.zeros((1, 8, 2))
    j[0, 3], j[0, 4], j[0, 6], j[0, 7] = r_elbow, r_wrist, l_elbow, l_wrist
    return j


def test_eq1_on_hand_made_points():
    j = _joints((0, 0), (5, 0), (10, 10), (10, 20))
    c = hand_centres(j, r=5 / 6)
    # the hand lies beyond the wrist by a fifth of the forearm: e + (w - e) * 6 / 5
    np.testing.assert_allclose(c[0, 0], (6, 0))
    np.testing.assert_allclose(c[0, 1], (10, 22))
    np.testing.assert_allclose(hand_centres(j, r=1.0), wrist_centres(j))
    np.testing.assert_allclose(hand_centres(j, r=0.5)[0, 0], (10, 0))


def test_missing_joints_give_nan_hands_and_windows_not_errors():
    j = _joints((0, 0), (np.nan, np.nan), (10, 10), (10, 20))
    c = hand_centres(j)
    assert np.isnan(c[0, 0]).all() and np.isfinite(c[0, 1]).all()
    w = hand_windows(c, np.array([[0, 0, 40, 100.0]]), alpha=0.1, image_size=(50, 120))
    assert np.isnan(w[0, 0]).all() and np.isfinite(w[0, 1]).all()
    with pytest.raises(ValueError, match="r must be"):
        hand_centres(j, r=0)


def test_window_side_is_alpha_h_and_centred():
    c = np.array([[[50.0, 60.0], [20.0, 30.0]]])
    w = hand_windows(c, np.array([[0, 0, 40, 200.0]]), alpha=0.1)
    np.testing.assert_allclose(w[0, 0], (40, 50, 20, 20))
    np.testing.assert_allclose(w[0, 1], (10, 20, 20, 20))


def test_windows_are_clipped_at_image_borders():
    c = np.array([[[3.0, 5.0], [98.0, 500.0]]])
    w = hand_windows(c, np.array([[0, 0, 40, 200.0]]), alpha=0.1, image_size=(100, 80))
    np.testing.assert_allclose(w[0, 0], (0, 0, 13, 15))      # window [-7, 13] x [-5, 15]
    assert np.isnan(w[0, 1]).all()                          # wholly below the image
    w2 = hand_windows(np.array([[[98.0, 40.0], [50, 40]]]), np.array([[0, 0, 40, 200.0]]),
                      alpha=0.1, image_size=(100, 80))
    np.testing.assert_allclose(w2[0, 0], (88, 30, 12, 20))


def test_points_in_windows_and_iou():
    w = np.array([[0, 0, 10, 10.0]])
    assert points_in_windows(np.array([[5, 5.0]]), w).tolist() == [True]
    assert points_in_windows(np.array([[11, 5.0]]), w).tolist() == [False]
    assert points_in_windows(np.array([[np.nan, 5.0]]), w).tolist() == [False]
    assert box_iou(np.array([0, 0, 10, 10.0]), np.array([5, 0, 10, 10.0])) == pytest.approx(50 / 150)
    assert box_iou(np.array([0, 0, 10, 10.0]), np.full(4, np.nan)) == 0.0


def test_crop_patches_resamples_exactly_and_handles_bad_windows():
    img = np.zeros((40, 60, 3), np.uint8)
    img[..., 0] = np.arange(60)[None, :]
    img[..., 1] = np.arange(40)[:, None]
    p = crop_patches(img, np.array([[10, 5, 8, 8.0], [np.nan] * 4]), size=8)
    assert p.shape == (2, 8, 8, 3) and p.dtype == np.uint8
    np.testing.assert_array_equal(p[0, :, :, 0], np.broadcast_to(np.arange(10, 18), (8, 8)))
    np.testing.assert_array_equal(p[0, :, :, 1], np.broadcast_to(np.arange(5, 13)[:, None], (8, 8)))
    assert (p[1] == 0).all()
    # a large window is area-averaged down: the mean of the ramp is preserved
    big = crop_patches(img, np.array([[0, 0, 40, 40.0]]), size=10)[0, :, :, 0].astype(float)
    assert abs(big.mean() - 19.5) < 1.0
    # a window partly outside repeats the border instead of failing
    edge = crop_patches(img, np.array([[-4, -4, 8, 8.0]]), size=8)
    assert edge.shape == (1, 8, 8, 3) and edge[0, 0, 0, 0] == 0
    with pytest.raises(ValueError, match="uint8"):
        crop_patches(img.astype(float), np.zeros((1, 4)), 8)


def _gathered_crop(img, x0, y0, x1, y1):
    """Reference for the border-replicating crop: an index gather with clipped indices."""
    rows = np.clip(np.arange(y0, y1), 0, img.shape[0] - 1)
    cols = np.clip(np.arange(x0, x1), 0, img.shape[1] - 1)
    return img[rows[:, None], cols[None, :]]


def test_replicated_crop_equals_an_index_gather():
    from pedphone_lib.hands.window import _replicated_crop

    img = np.random.default_rng(0).integers(0, 256, (30, 40, 3), dtype=np.uint8)
    for x0, y0, x1, y1 in [(5, 5, 20, 25), (-6, -3, 12, 9), (30, 20, 52, 41), (-10, -10, 60, 50),
                           (-20, -20, -5, -8), (45, 35, 50, 39), (0, 0, 40, 30)]:
        np.testing.assert_array_equal(_replicated_crop(img, x0, y0, x1, y1), _gathered_crop(img, x0, y0, x1, y1))
