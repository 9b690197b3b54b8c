"""Stage helpers that notebooks 03 and 07 call: the object-transfer table, the calibration
bins, and which GPDM a figure shows."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from pedphone_lib.constants import OBJECTS
from pedphone_lib.hands.stage import object_transfer, reliability_bins
from pedphone_lib.tracking.stage import pick_model


def test_object_transfer_counts_rates_and_the_majority_fallback():
    # 4 hands of object 1, 2 of object 0; object 2.. never occur
    truth = np.array([[1, 1], [1, 1], [0, 0]])
    found = np.array([[1, 1], [0, -1], [0, 1]])      # one hand without a scoring exemplar
    t = object_transfer(truth, found, truth, majority=1)
    rows = {r[0]: r for r in t["rows"]}
    # object 1: truth 4, predicted 1, 1, -1 -> majority 1, 1 (from a true 0) = 4 predictions, 3 right
    assert rows[OBJECTS[1]][1] == 4
    assert rows[OBJECTS[1]][2] == 3 / 4 and rows[OBJECTS[1]][3] == 3 / 4
    assert np.isclose(rows[OBJECTS[1]][4], 0.75)
    # object 0: truth 2, predicted twice (one right)
    assert rows[OBJECTS[0]][2] == 1 / 2 and rows[OBJECTS[0]][3] == 1 / 2
    # an object that never occurs: no recall, no precision, F1 0; the annotated windows are perfect
    absent = rows[OBJECTS[2]]
    assert np.isnan(absent[2]) and np.isnan(absent[3]) and absent[4] == 0.0 and np.isnan(absent[6])
    assert rows[OBJECTS[1]][6] == 1.0 and t["accuracy_annotated"] == 1.0
    assert rows[OBJECTS[1]][5] == 1.0 and rows[OBJECTS[0]][5] == 0.0
    assert t["no_match"] == 1 and t["accuracy"] == 4 / 6 and t["accuracy_majority"] == 4 / 6
    assert t["cm"].sum() == 6 and t["cm"][0, 1] == 1
    assert t["rows"][-1][0] == "overall accuracy" and t["rows"][-1][1] == 6


def test_reliability_bins_keep_only_full_bins():
    p = np.r_[np.full(30, 0.05), np.full(30, 0.95), np.full(5, 0.5)]
    hit = np.r_[np.zeros(27), np.ones(3), np.ones(30), np.ones(5)]
    centres, freq, cnt = reliability_bins(p, hit)
    assert cnt == [30, 30] and np.allclose(centres, [0.05, 0.95]) and np.allclose(freq, [0.1, 1.0])


def test_pick_model_prefers_plain_walking_then_the_largest():
    m = lambda n: SimpleNamespace(X_=np.zeros((n, 2)))  # noqa: E731
    bank = {"texting/left": m(50), "none/left": m(10), "texting/away": m(5), "phone_call/away": m(9)}
    assert pick_model(bank, "left") == "none/left"
    assert pick_model(bank, "away") == "phone_call/away"
    assert pick_model(bank, "towards") is None
