"""What can go wrong in the exemplar-SVM ensemble: its error and why an exemplar is muted."""
from __future__ import annotations

from enum import IntEnum


class ESVMError(ValueError):
    """Bad input to the exemplar-SVM ensemble; the message says what and where."""


class MuteReason(IntEnum):
    """Why an exemplar gives no score (0: it is live).  Stored as its text (:attr:`text`)."""

    LIVE = 0
    NO_WINDOW = 1            # the training hand had no window (a joint missing)
    NO_NEGATIVES = 2         # no admissible negative in the mining pool
    NO_CALIBRATION_POSITIVES = 3
    NO_CALIBRATION_NEGATIVES = 4
    SLOPE_NOT_POSITIVE = 5   # the Platt sigmoid would rank better matches lower
    NOT_CONVERGED = 6        # the Platt fit did not converge

    @property
    def text(self) -> str:
        return _TEXTS[self]


_TEXTS = {MuteReason.LIVE: "", MuteReason.NO_WINDOW: "missing hand window",
          MuteReason.NO_NEGATIVES: "no negatives found by mining",
          MuteReason.NO_CALIBRATION_POSITIVES: "no calibration positives",
          MuteReason.NO_CALIBRATION_NEGATIVES: "no calibration negatives",
          MuteReason.SLOPE_NOT_POSITIVE: "calibration slope not positive",
          MuteReason.NOT_CONVERGED: "calibration did not converge"}
# The stored texts, indexed by reason.
MUTE_REASONS = tuple(r.text for r in MuteReason)
