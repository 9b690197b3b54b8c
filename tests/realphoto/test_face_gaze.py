"""The gaze cue from BlazePose's face points: turn and tilt on hand-made faces, and maps shaped
as the gaze network's."""
import numpy as np
import pytest

from pedphone_lib.gaze.network import GRID, N_CELLS
from pedphone_lib.realphoto import face_gaze as fg
from pedphone_lib.realphoto.landmarks import N_POSE, P


def _face(nose, ears=((90.0, 100.0), (110.0, 100.0)), eyes=((95.0, 96.0), (105.0, 96.0)),
          mouth=((97.0, 108.0), (103.0, 108.0))) -> np.ndarray:
    """One BlazePose row: ears 20 px apart at y = 100, eyes 4 px above, mouth 8 px below."""
    pose = np.zeros((N_POSE, 2))
    pose[P["left_ear"]], pose[P["right_ear"]] = ears
    pose[P["left_eye"]], pose[P["right_eye"]] = eyes
    pose[P["mouth_left"]], pose[P["mouth_right"]] = mouth
    pose[P["nose"]] = nose
    return pose


def test_turn_and_tilt_are_the_nose_offset_from_the_ears_in_head_sizes():
    pose = np.stack([_face((100.0, 100.0)), _face((105.0, 108.0)), np.full((N_POSE, 2), np.nan)])
    uv, centre = fg.head_orientation(pose)
    # head size: max(ear distance 20, 2 x eyes-to-mouth 24) = 24
    np.testing.assert_allclose(uv[:2], [[0.0, 0.0], [5 / 24, 8 / 24]])
    np.testing.assert_allclose(centre[:2], [[100.0, 100.0], [100.0, 100.0]])
    assert np.isnan(uv[2]).all()


def test_a_side_on_head_keeps_its_size_from_the_face_height():
    # ears 2 px apart (seen side-on): the size is 2 x eyes-to-mouth, not the ear distance
    pose = _face((112.0, 100.0), ears=((99.0, 100.0), (101.0, 100.0)))[None]
    uv, _ = fg.head_orientation(pose)
    np.testing.assert_allclose(uv[0], [12 / 24, 0.0])


def test_maps_put_their_peak_where_the_head_points_and_sum_to_one():
    boxes = np.tile([[70.0, 75.0, 60.0, 130.0]], (3, 1))       # frame: 130 px square around the box centre
    pose = np.stack([_face((100.0, 100.0)), _face((100.0, 110.0)), np.full((N_POSE, 2), np.nan)])
    maps, valid = fg.face_gaze_maps(pose, boxes, reach=1.0, sigma=1.0)
    assert maps.shape == (3, N_CELLS) and maps.dtype == np.float32
    np.testing.assert_allclose(maps.sum(1), 1.0, rtol=1e-5)
    np.testing.assert_array_equal(valid, [True, True, False])
    np.testing.assert_allclose(maps[2], 1.0 / N_CELLS)
    x0, y0, side = 100.0 - 65.0, 140.0 - 65.0, 130.0
    for k, target in ((0, (100.0, 100.0)), (1, (100.0, 100.0 + 130.0 * 10 / 24))):
        row, col = divmod(int(maps[k].argmax()), GRID)
        assert col == int((target[0] - x0) / side * GRID) and row == int((target[1] - y0) / side * GRID)
    # a bowed head's blob lies lower in the frame than a level one's
    assert divmod(int(maps[1].argmax()), GRID)[0] > divmod(int(maps[0].argmax()), GRID)[0]


def test_a_target_outside_the_frame_is_clamped_onto_its_border():
    maps, _ = fg.face_gaze_maps(_face((160.0, 100.0))[None], np.array([[70.0, 80.0, 60.0, 130.0]]), reach=5.0)
    assert divmod(int(maps[0].argmax()), GRID)[1] == GRID - 1


def test_bad_input_is_named():
    with pytest.raises(fg.FaceGazeError, match="pose must be"):
        fg.head_orientation(np.zeros((2, 5, 2)))
    with pytest.raises(fg.FaceGazeError, match="boxes must be"):
        fg.face_gaze_maps(np.zeros((2, N_POSE, 2)), np.zeros((3, 4)))
    with pytest.raises(fg.FaceGazeError, match="positive"):
        fg.face_gaze_maps(np.zeros((1, N_POSE, 2)), np.zeros((1, 4)), sigma=0.0)
