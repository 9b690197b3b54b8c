"""Sequential classification: the hand evidence is refreshed only every n frames (paper V-B)."""
import numpy as np
import pytest

from pedphone_lib.tracking.sequential import classify_sequence


class FakeClassifier:
    """Stands in for ActivityClassifier: the hand term is the mean score the hand-score
    input returns, gaze and prior come from the gaze feature."""

    def __init__(self):
        self.hand_calls = []

    def cue_terms(self, joints, boxes, gaze, hand_scores=None, hand_term=None):
        if hand_term is not None:  # reused evidence: no exemplar may run
            assert hand_scores is None
            hand = np.asarray(hand_term, float).reshape(1, 3)
        else:
            ex = np.zeros((1, 3, 2), int)
            s = hand_scores(ex) if callable(hand_scores) else hand_scores[:, :, :3].transpose(0, 2, 1)
            hand = np.repeat(s.mean(axis=(1, 2))[:, None], 3, axis=1)
        g = np.asarray(gaze)[:, :3]
        # K = 4 neighbours: rows p .. p + 3 where p is the first joint's x, so shifting the pose
        # by s shares 4 - s of them
        p = int(np.asarray(joints)[0, 0, 0])
        return {"gaze": g, "hand": hand, "prior": np.full((1, 3), 1 / 3), "scores": None,
                "idx": np.arange(p, p + 4)[None]}

    def decide(self, terms):
        return np.argmax(terms["gaze"] + terms["hand"] * np.array([0.0, 1.0, 0.0]), axis=1)


def test_hand_evidence_is_cached_between_refreshes():
    T = 12
    gaze = np.zeros((T, 3))
    gaze[:, 2] = 0.5  # class 2 wins unless the hand term pushes class 1
    boxes = np.tile([0.0, 0.0, 10.0, 20.0], (T, 1))
    joints = np.zeros((T, 8, 2))
    calls = []

    def scores(t):
        calls.append(t)
        return np.full((2, 3), 1.0 if t == 5 else 0.0)  # strong hand evidence only on frame 5

    out = classify_sequence(FakeClassifier(), boxes, gaze, joints=joints, esvm_every=5, hand_scores=scores)
    assert calls == [0, 5, 10] and out["esvm_frames"].tolist() == [0, 5, 10]
    # frames 5-9 reuse frame 5's hand evidence, frames 10-11 frame 10's
    assert out["pred"].tolist() == [2] * 5 + [1] * 5 + [2] * 2
    np.testing.assert_allclose(out["hand"][5:10], 1.0)
    assert out["ms"].shape == (T,) and np.all(out["ms"] >= 0)
    every = classify_sequence(FakeClassifier(), boxes, gaze, joints=joints, esvm_every=1, hand_scores=scores)
    assert len(every["esvm_frames"]) == T and every["pred"].tolist() == [2] * 5 + [1] + [2] * 6


def test_adaptive_refresh_when_the_neighbours_change():
    T = 10
    gaze = np.zeros((T, 3))
    boxes = np.tile([0.0, 0.0, 10.0, 20.0], (T, 1))
    joints = np.zeros((T, 8, 2))
    joints[3:, 0, 0] = 1      # frame 3: 3 of 4 neighbours shared with frame 0
    joints[6:, 0, 0] = 3      # frame 6: 1 of 4 shared with frame 0
    calls = []

    def scores(t):
        calls.append(t)
        return np.zeros((2, 3))

    kw = dict(joints=joints, esvm_every=100, hand_scores=scores)
    assert classify_sequence(FakeClassifier(), boxes, gaze, **kw)["esvm_frames"].tolist() == [0]
    calls.clear()
    out = classify_sequence(FakeClassifier(), boxes, gaze, refresh_overlap=0.5, **kw)
    # overlap 3/4 at frame 3 keeps the cached term; 1/4 at frame 6 reruns the ESVMs, and
    # frames 7-9 share all neighbours with frame 6
    assert out["esvm_frames"].tolist() == [0, 6] and calls == [0, 6]
    out = classify_sequence(FakeClassifier(), boxes, gaze, refresh_overlap=1.0, **kw)
    assert out["esvm_frames"].tolist() == [0, 3, 6]
    with pytest.raises(ValueError, match="refresh_overlap"):
        classify_sequence(FakeClassifier(), boxes, gaze, refresh_overlap=1.5, **kw)
