"""The classifier on the smoke profile's real stage files.

Called by the smoke run in ``test_notebooks.py`` right after the notebooks have written
fresh, mutually consistent stage files (stage files left in ``data/`` by earlier runs may
come from different code, so this is not a free-standing test).

``predict`` from raw images and boxes must reproduce, through the saved pose network,
exemplar SVMs and gaze network, exactly the cues the stage files hold; nothing else (no
ground truth) enters.
"""

import numpy as np

from pedphone_lib import paths

NEEDED = [("01_pose", "estimates_singles.npz"), ("01_pose", "cpm_finetuned.pt"), ("03_esvm", "ensemble.npz"),
          ("03_esvm", "scores_singles.npz"), ("04_gaze", "features_singles.npz"), ("04_gaze", "gaze_net.pt")]


def check_predict_reproduces_stage_cues():
    missing = [f"{s}/{f}" for s, f in NEEDED if not (paths.work_dir("smoke", 0, s) / f).exists()]
    assert not missing, f"smoke stage files missing: {missing}"
    from pedphone_lib.classify import classifier_from_stages, load_stage_cues

    cues = load_stage_cues("smoke", 0)
    te = np.flatnonzero(cues["split"] == "test")[:5]
    clf = classifier_from_stages("smoke", 0, K=25, quiet=True)  # K cut to the small smoke split
    from_images = clf.terms_from_images(list(cues["image_paths"][te]), cues["boxes"][te])
    from_files = clf.cue_terms(cues["joints"][te], cues["boxes"][te], cues["gaze"][te], cues["p"][te])
    np.testing.assert_allclose(from_images["joints"], cues["joints"][te], atol=1e-3)
    # the joints agree to float noise (crops are batched differently), and a hand window whose
    # edge sits on a pixel boundary may move by one pixel: a hand term can then differ by ~1e-4
    np.testing.assert_allclose(from_images["scores"], from_files["scores"], atol=2e-3)
    pred = clf.predict(list(cues["image_paths"][te]), cues["boxes"][te])
    np.testing.assert_array_equal(pred, clf.decide(from_files))
    pr = clf.predict_proba(list(cues["image_paths"][te]), cues["boxes"][te])
    assert pr.shape == (len(te), 3) and np.allclose(pr.sum(1), 1)
