"""Neighbour evidence for a batch of pedestrians and the cross-validated 9-d score vectors
that the late fusion of section IV-E (:mod:`.late_fusion`) learns from.

The 9-d score vector of a pedestrian is ``[G_0, G_1, G_2, H_0, H_1, H_2, P_0, P_1, P_2]``
(gaze, hand and prior evidence for none, texting, phone call; :data:`SCORE_COLUMNS`).
For the train split they are computed by stratified k-fold cross-validation: the
pedestrians of one fold get their neighbours from the other folds only, so the fusion
SVM learns from scores that look like the scores of unseen test pedestrians.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable, Union

import numpy as np
from sklearn.model_selection import StratifiedKFold

from ..constants import ACTIVITIES, CELLPHONE, N_CLASSES
from . import evidence as ev
from .neighbours import PoseNeighbours

SCORE_COLUMNS = tuple(f"{t}_{a}" for t in ev.TERMS for a in ACTIVITIES)
# Score-vector subsets of Table IV (pose = the kNN prior, eq. 9).
CUE_SETS = {
    "hand_only": ("hand",),
    "pose_only": ("prior",),
    "pose_hands": ("hand", "prior"),
    "pose_hands_gaze": ("gaze", "hand", "prior"),
}
# How the cue sets read in figures and prose (the paper's row names of Table IV).
CUE_SET_LABELS = {"hand_only": "hand only", "pose_only": "pose only", "pose_hands": "pose + hands",
                  "pose_hands_gaze": "pose + hands + gaze"}

# Either the full score matrix (N, 2, E) of every exemplar on the [right, left] hand
# windows of each query, or a function mapping the exemplars to score, (N, K, 2) int
# (-1 = none), to their scores (N, K, 2) on the query's same-side window.
HandScores = Union[np.ndarray, Callable[[np.ndarray], np.ndarray]]

def cue_columns(cues) -> np.ndarray:
    """Indices into the 9-d score vector of a cue set (a :data:`CUE_SETS` name or terms)."""
    terms = CUE_SETS[cues] if isinstance(cues, str) else tuple(cues)
    for t in terms:
        if t not in ev.TERMS:
            raise ValueError(f"unknown cue {t!r}: expected a subset of {ev.TERMS} or one of {tuple(CUE_SETS)}")
    return np.array([ev.TERMS.index(t) * N_CLASSES + c for t in ev.TERMS if t in terms for c in range(N_CLASSES)])


@dataclass
class ExemplarIndex:
    """Which exemplar SVM belongs to which train pedestrian's hand.

    ``ped_exemplar`` (n_train, 2) int: exemplar index of the [right, left] hand of each
    train pedestrian, -1 where there is none or it is muted.  ``is_phone`` (E,) bool:
    the exemplar's object is a cellphone.
    """

    ped_exemplar: np.ndarray
    is_phone: np.ndarray

    @classmethod
    def from_arrays(cls, exemplar_ped, exemplar_hand, exemplar_object, n_train: int,
                    muted=None) -> "ExemplarIndex":
        """Build from the ensemble's per-exemplar arrays (all (E,)); ``exemplar_ped``
        indexes the train pedestrians in the order the classifier is fitted on."""
        ped = np.asarray(exemplar_ped, dtype=np.int64)
        hand = np.asarray(exemplar_hand, dtype=np.int64)
        obj = np.asarray(exemplar_object, dtype=np.int64)
        E = len(ped)
        if hand.shape != (E,) or obj.shape != (E,):
            raise ValueError(f"exemplar arrays differ in length: ped {ped.shape}, hand {hand.shape}, "
                             f"object {obj.shape}")
        muted = np.zeros(E, bool) if muted is None else np.asarray(muted, bool)
        if E and (ped.min() < 0 or ped.max() >= n_train):
            raise ValueError(f"exemplar_ped must index the {n_train} train pedestrians, got {ped.min()}..{ped.max()}")
        if E and not np.isin(hand, (0, 1)).all():
            raise ValueError("exemplar_hand must be 0 (right) or 1 (left)")
        table = np.full((n_train, 2), -1, dtype=np.int64)
        live = np.flatnonzero(~muted)
        # first live exemplar of each (pedestrian, hand) wins
        for e in live[::-1]:
            table[ped[e], hand[e]] = e
        return cls(ped_exemplar=table, is_phone=obj == CELLPHONE)

    @property
    def n_exemplars(self) -> int:
        return len(self.is_phone)

    def neighbour_exemplars(self, idx) -> np.ndarray:
        """(N, K, 2): exemplar of the [right, left] hand of each neighbour (-1 = none)."""
        return self.ped_exemplar[np.asarray(idx)]

    def gather(self, hand_scores: HandScores, idx) -> tuple[np.ndarray, ...]:
        """Per-neighbour ``(p_right, p_left, phone_right, phone_left)``, each (N, K)."""
        ex = self.neighbour_exemplars(idx)
        have = ex >= 0
        if callable(hand_scores):
            s = np.asarray(hand_scores(ex), dtype=np.float64)
            if s.shape != ex.shape:
                raise ValueError(f"hand score function returned {s.shape}, expected {ex.shape}")
        else:
            p = np.asarray(hand_scores)
            if p.ndim != 3 or p.shape[0] != ex.shape[0] or p.shape[1] != 2 or p.shape[2] != self.n_exemplars:
                raise ValueError(f"hand scores must be (N, 2, E) = ({ex.shape[0]}, 2, {self.n_exemplars}), "
                                 f"got {p.shape}")
            n = np.arange(ex.shape[0])[:, None]
            s = np.stack([p[n, 0, np.maximum(ex[..., 0], 0)], p[n, 1, np.maximum(ex[..., 1], 0)]], axis=-1)
        s = np.where(have, np.nan_to_num(s, nan=0.0), 0.0)
        phone = have & self.is_phone[np.maximum(ex, 0)]
        return s[..., 0], s[..., 1], phone[..., 0], phone[..., 1]


class NeighbourEvidence:
    """The train pedestrians' cues behind eqs. 7-9, with a k-d tree over their poses.

    Args (all over the n train pedestrians, one order):
        X (n, 23) pose features; y (n,) activity; H (n, D) gaze features;
        exemplars: :class:`ExemplarIndex` of their hands' exemplar SVMs;
        rows: optional subset of train rows the tree indexes (cross-validation), the
        returned neighbour indices still address all n rows.
    """

    def __init__(self, X, y, H, exemplars: ExemplarIndex, rows=None):
        self.X = np.asarray(X, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.int64)
        self.H = np.asarray(H, dtype=np.float64)
        self.exemplars = exemplars
        n = len(self.X)
        if len(self.y) != n or len(self.H) != n or len(exemplars.ped_exemplar) != n:
            raise ValueError(f"train cues differ in length: X {len(self.X)}, y {len(self.y)}, "
                             f"H {len(self.H)}, exemplar table {len(exemplars.ped_exemplar)}")
        self.rows = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
        self.tree = PoseNeighbours().fit(self.X[self.rows])
        self._Hn = ev.unit_rows(self.H)

    def neighbours(self, Xq, K: int) -> tuple[np.ndarray, np.ndarray]:
        """(distances, train-row indices), each (N, K'), nearest first."""
        d, i = self.tree.query(Xq, K)
        return d, self.rows[i]

    def terms(self, Xq, Hq, hand_scores: HandScores | None, K: int, idx=None,
              hand_term=None) -> dict[str, np.ndarray]:
        """Evidence terms of N queries: dict with ``gaze``, ``hand``, ``prior`` (N, C),
        ``idx`` (N, K') neighbour train rows, ``dist`` (N, K') and ``sim`` (N, K') gaze
        cosine similarities.  ``hand_scores``: see :data:`HandScores`.  ``hand_term``
        (N, C), if given, is used as the hand evidence as it is (no exemplar is run): the
        sequential mode's reuse of an earlier frame's eq. 8."""
        if idx is None:
            dist, idx = self.neighbours(Xq, K)
        else:
            dist = np.full(np.shape(idx), np.nan)
        y_nb = self.y[idx]
        qn = ev.unit_rows(Hq)
        if qn.shape[1] != self._Hn.shape[1]:
            raise ValueError(f"query gaze features have {qn.shape[1]} dims, train ones {self._Hn.shape[1]}")
        sim = np.einsum("nd,nkd->nk", qn, self._Hn[idx]) if len(qn) <= 8 else ev.gaze_similarity(qn, self._Hn, idx)
        if hand_term is not None:
            hand = np.asarray(hand_term, dtype=np.float64).reshape(len(idx), N_CLASSES)
        elif hand_scores is None:
            raise ValueError("terms: give hand_scores (or a precomputed hand_term)")
        else:
            hand = ev.hand_evidence(*self.exemplars.gather(hand_scores, idx), y_nb)
        return {
            "gaze": ev.gaze_evidence(sim, y_nb),
            "hand": hand,
            "prior": ev.prior_evidence(y_nb),
            "idx": idx, "dist": dist, "sim": sim,
        }


def score_vectors(terms: dict[str, np.ndarray]) -> np.ndarray:
    """The 9-d score vectors (N, 9) in :data:`SCORE_COLUMNS` order."""
    return np.concatenate([terms[t] for t in ev.TERMS], axis=1)


def split_scores(S) -> dict[str, np.ndarray]:
    """Inverse of :func:`score_vectors`: (N, 9) -> {"gaze", "hand", "prior"} (N, C)."""
    S = np.asarray(S)
    return {t: S[:, k * N_CLASSES:(k + 1) * N_CLASSES] for k, t in enumerate(ev.TERMS)}


def caveat(message: str, notes: list | None, stacklevel: int = 2) -> None:
    """Report a caveat of a fit: append it to ``notes`` when the caller passes a list (and
    reports or inspects them itself), else warn."""
    if notes is None:
        warnings.warn(message, stacklevel=stacklevel + 1)
    else:
        notes.append(message)


def stratified_folds(y, n_folds: int = 5, seed: int = 0, notes: list | None = None) -> np.ndarray:
    """Fold id (n,) of each train pedestrian, stratified by class, shuffled by ``seed``.

    Classes with fewer members than folds are spread over as many folds as they have
    members (the other folds lack them; a warning names them, or a line in ``notes`` when
    it is a list: see :func:`caveat`).  ``n_folds`` is cut to n when the set is tiny; at
    least 2 folds are required.
    """
    y = np.asarray(y, dtype=np.int64)
    n_folds = min(int(n_folds), len(y))
    if n_folds < 2:
        raise ValueError(f"cross-validation needs at least 2 train pedestrians and 2 folds, got n = {len(y)}")
    counts = np.bincount(y, minlength=N_CLASSES)
    few = [ACTIVITIES[c] if c < len(ACTIVITIES) else str(c) for c in range(len(counts)) if 0 < counts[c] < n_folds]
    if few:
        caveat(f"classes {few} have fewer than {n_folds} train pedestrians: some folds lack them "
               "(their evidence there comes only from the other folds)", notes)
    folds = np.empty(len(y), dtype=np.int64)
    with warnings.catch_warnings():
        # scikit-learn's own warning about the same small classes, said above in our words
        warnings.filterwarnings("ignore", message="The least populated class", category=UserWarning)
        skf = StratifiedKFold(n_splits=n_folds, shuffle=True, random_state=seed)
        for f, (_, test) in enumerate(skf.split(np.zeros(len(y)), y)):
            folds[test] = f
    return folds


def cv_score_vectors(X, y, H, exemplars: ExemplarIndex, hand_scores, K: int,
                     n_folds: int = 5, seed: int = 0, folds=None, notes: list | None = None) -> dict[str, np.ndarray]:
    """9-d score vectors of the train split by stratified k-fold cross-validation.

    ``hand_scores`` (n, 2, E): every exemplar's calibrated score on every train
    pedestrian's [right, left] window.  The pedestrians of fold f are queried against a
    tree over the other folds only, and gather only those folds' exemplars.  Returns
    ``scores`` (n, 9), ``folds`` (n,), ``idx`` (n, K') neighbour train rows.  Caveats
    (small classes, K cut) are warned, or appended to ``notes`` (see :func:`caveat`).
    """
    y = np.asarray(y, dtype=np.int64)
    folds = stratified_folds(y, n_folds, seed, notes) if folds is None else np.asarray(folds, dtype=np.int64)
    p = np.asarray(hand_scores)
    scores = np.zeros((len(y), 3 * N_CLASSES))
    kk = min(int(K), int(min(np.sum(folds != f) for f in np.unique(folds))))
    if kk < int(K):
        caveat(f"K = {K} exceeds the train pedestrians outside a fold; using K = {kk} "
               "in cross-validation", notes)
    idx_all = np.zeros((len(y), kk), dtype=np.int64)
    for f in np.unique(folds):
        q = np.flatnonzero(folds == f)
        model = NeighbourEvidence(X, y, H, exemplars, rows=np.flatnonzero(folds != f))
        t = model.terms(np.asarray(X)[q], np.asarray(H)[q], p[q], kk)
        scores[q] = score_vectors(t)
        idx_all[q] = t["idx"]
    return {"scores": scores, "folds": folds, "idx": idx_all}
