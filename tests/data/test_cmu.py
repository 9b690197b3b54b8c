"""BVH reader for the CMU walks (skipped when the real data folder is absent)."""
import numpy as np
import pytest

from pedphone_lib.data import cmu

FILES = cmu.walk_files()
needs_cmu = pytest.mark.skipif(not FILES, reason="CMU walks folder absent (paths.cmu_walks_dir())")


@needs_cmu
def test_reads_one_walk_with_rigid_bones_and_right_on_right():
    bvh = cmu.load_bvh(FILES[0])
    assert bvh.fps == 120.0
    pos = bvh.positions()
    assert pos.shape == (bvh.n_frames, len(bvh.names), 3) and np.isfinite(pos).all()
    # bone lengths are constant over the clip (forward kinematics is rigid)
    a, b = bvh.index("RightShoulder"), bvh.index("RightElbow")
    length = np.linalg.norm(pos[:, a] - pos[:, b], axis=1)
    assert np.ptp(length) < 1e-9 and 0.15 < length.mean() < 0.45

    ub = cmu.upper_body_positions(FILES[0], fps=30)
    assert ub.shape == ((bvh.n_frames - 1) // 4 + 1, 8, 3)
    np.testing.assert_allclose(ub[1, 1], pos[4, bvh.index("Neck")])
    # head above neck above shoulders (y up), shoulders ~ 0.3-0.5 m apart
    assert (ub[:, 0, 1] > ub[:, 1, 1]).all() and (ub[:, 1, 1] > ub[:, 2, 1]).all()
    width = np.linalg.norm(ub[:, 5] - ub[:, 2], axis=1)
    assert 0.25 < width.mean() < 0.55
    # the walker moves forward along its facing direction
    fwd = cmu.facing_direction(ub)
    step = ub[-1, 1] - ub[0, 1]
    step[1] = 0
    assert np.dot(fwd, step / np.linalg.norm(step)) > 0.9
    # seen from the front the walker's left shoulder is on the image right; from behind, left
    front, back = cmu.project(ub, 0.0), cmu.project(ub, 180.0)
    assert (front[:, 5, 0] > front[:, 2, 0]).all() and (back[:, 5, 0] < back[:, 2, 0]).all()
    assert (front[:, 0, 1] < front[:, 1, 1]).all()  # head above neck in the image (y down)


def test_resample_interpolates_and_subsamples():
    x = np.arange(10.0)[:, None]
    assert cmu.resample(x, 120, 30)[:, 0].tolist() == [0.0, 4.0, 8.0]
    np.testing.assert_allclose(cmu.resample(x, 100, 40)[:, 0], [0, 2.5, 5, 7.5])


def test_bad_file_names_the_line(tmp_path):
    p = tmp_path / "bad.bvh"
    p.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 2 Xposition Foo\n}\nMOTION\n")
    with pytest.raises(cmu.BVHError, match=r"bad.bvh, line 5"):
        cmu.load_bvh(p)
    p.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 1 Xposition\n}\n"
                 "MOTION\nFrames: 2\nFrame Time: 0.01\n1.0\n")
    with pytest.raises(cmu.BVHError, match="2 frames but only 1"):
        cmu.load_bvh(p)


@needs_cmu
def test_the_cmu_check_tracks_with_the_filter_it_is_given():
    """The real-gait check uses the particles and filter keywords it is passed (as notebook 07's
    parameters), and says how many it tracked, on how many frames, in how long."""
    from pedphone_lib.tracking import cmu_gait

    quiet = dict(log=lambda *a: None)
    refined = cmu_gait.run_check(FILES, "smoke", 0, n_particles=3, **quiet)
    plain = cmu_gait.run_check(FILES, "smoke", 0, n_particles=3, filter_kw={"refine": False}, **quiet)
    assert refined["n_particles"] == plain["n_particles"] == 3 and refined["frames"] == plain["frames"] > 0
    assert refined["track_ms"] > 0
    vp = next(iter(refined["per_view"]))
    assert refined["per_view"][vp]["pred_tracked"].shape == refined["per_view"][vp]["true"].shape
    assert not np.allclose(refined["per_view"][vp]["pred_tracked"], plain["per_view"][vp]["pred_tracked"])
    np.testing.assert_array_equal(refined["per_view"][vp]["pred_untracked"], plain["per_view"][vp]["pred_untracked"])
