"""PCK (paper Table II metric) on hand-made cases."""
import numpy as np
import pytest

from pedphone_lib.metrics import PCK_THRESHOLDS, pck, pck_curve, pck_sizes


def _case():
    true = np.zeros((2, 3, 2))
    true[0] = [[10, 10], [20, 20], [30, 30]]
    true[1] = [[50, 50], [60, 60], [70, 70]]
    boxes = np.array([[0, 0, 50, 100], [0, 0, 200, 40]], float)  # sizes 100 and 200
    vis = np.full((2, 3), 2)
    return true, vis, boxes


def test_exact_prediction_is_all_correct():
    true, vis, boxes = _case()
    np.testing.assert_array_equal(pck(true.copy(), true, vis, boxes), [1.0, 1.0, 1.0])


def test_boundary_is_inclusive_and_just_beyond_is_wrong():
    true, vis, boxes = _case()
    pred = true.copy()
    pred[0, 0] += [12, 16]          # distance 20 = 0.2 * 100: on the boundary -> correct
    pred[1, 0] += [0, 40.001]       # 0.2 * 200 = 40: just beyond -> wrong
    pred[0, 1] += [20.001, 0]       # just beyond for the size-100 box -> wrong
    pred[1, 1] += [24, 32]          # 40 exactly -> correct
    np.testing.assert_allclose(pck(pred, true, vis, boxes, thr=0.2), [0.5, 0.5, 1.0])


def test_size_is_max_of_box_side():
    np.testing.assert_array_equal(pck_sizes([[0, 0, 50, 100], [3, 4, 200, 40]]), [100, 200])
    np.testing.assert_array_equal(pck_sizes([[0, 0, 50, 100]], norm="height"), [100])
    with pytest.raises(ValueError, match="no positive size"):
        pck_sizes([[0, 0, 0, 0]])


def test_missing_joints_are_excluded_and_missing_predictions_are_wrong():
    true, vis, boxes = _case()
    pred = true.copy()
    pred[0, 2] += [100, 0]          # wrong, but the joint is not labelled -> excluded
    vis[0, 2] = 0
    true[1, 1] = np.nan             # NaN truth -> excluded
    pred[0, 1] = np.nan             # labelled joint without a prediction -> wrong
    r = pck(pred, true, vis, boxes)
    np.testing.assert_allclose(r, [1.0, 0.0, 1.0])
    vis[:, 0] = 0
    assert np.isnan(pck(pred, true, vis, boxes)[0])


def test_curve_is_monotone_and_matches_pck():
    rng = np.random.default_rng(0)
    true, vis, boxes = _case()
    true = np.repeat(true, 20, axis=0)
    boxes = np.repeat(boxes, 20, axis=0)
    vis = np.repeat(vis, 20, axis=0)
    pred = true + rng.normal(0, 15, true.shape)
    c = pck_curve(pred, true, vis, boxes)
    assert c.shape == (len(PCK_THRESHOLDS), 3)
    assert np.all(np.diff(c, axis=0) >= 0)
    i = list(PCK_THRESHOLDS).index(0.2)
    np.testing.assert_allclose(c[i], pck(pred, true, vis, boxes, 0.2))


def test_shape_errors_name_the_problem():
    true, vis, boxes = _case()
    with pytest.raises(ValueError, match="vis"):
        pck(true, true, vis[:, :2], boxes)
    with pytest.raises(ValueError, match="boxes"):
        pck(true, true, vis, boxes[:1])


def test_facing_accuracy_on_hand_made_yaws():
    from pedphone_lib.metrics import facing_accuracy

    true = np.array([0, 10, 180, 170, 90, 270, 45, np.nan])
    pred = np.array([20, 190, 175, 350, 80, 100, 45, 0])
    r = facing_accuracy(pred, true)
    # front/back people: 0, 10, 180, 170, 45 -> signs right for 0, 180, 45 (10->190 and 170->350 wrong)
    assert r["n_front_back"] == 5 and np.isclose(r["front_back"], 3 / 5)
    # sideways people: 90, 270, 45 -> 90->80 right, 270->100 wrong, 45->45 right
    assert r["n_left_right"] == 3 and np.isclose(r["left_right"], 2 / 3)
    # errors (deg) 20, 180, 5, 180, 10, 170, 0 -> median 20
    assert np.isclose(r["median_error_deg"], 20.0)
    with pytest.raises(ValueError, match="facing_accuracy"):
        facing_accuracy([0, 1], [0])


def test_facing_kind_splits_front_back_and_side():
    from pedphone_lib.metrics import facing_kind

    assert list(facing_kind([0, 44, 316, 45.5, 90, 136, 180, 224, 270, -10, np.nan])) == [
        "front", "front", "front", "side", "side", "back", "back", "back", "side", "front", "side"]
