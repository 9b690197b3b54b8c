"""The three evidence terms of section IV-E (eqs. 7, 8, 9) and the MAP decision (eq. 10).

Every function works on whole batches: ``N`` query pedestrians, each with its ``K``
neighbours from the train split, as ``(N, K)`` arrays; nothing loops over neighbours.
``C`` = 3 classes (0 none, 1 texting, 2 phone call).

For the query ``o`` and its neighbour ``i`` (activity ``y_i``):

* gaze (eq. 7):  ``G[c] = max_i cos(h_o, h_i) * 1[y_i = c]``;
* hand (eq. 8):  ``H[0] = min(max_i p_i^l 1[y_i = 0], max_i p_i^r 1[y_i = 0])`` and, for
  ``c = 1, 2``, ``H[c] = max_i (p_i^l 1[o_i^l = phone] + p_i^r 1[o_i^r = phone]) 1[y_i = c]``,
  where ``p_i^h`` is the calibrated best score of the exemplar SVM of neighbour ``i``'s
  hand ``h`` on the query's hand-``h`` window;
* prior (eq. 9): ``P[c] = (1/K) sum_i 1[y_i = c]``;
* MAP (eq. 10):  ``y* = argmax_c G[c] H[c] P[c]``.

Defined behaviour on degenerate input: a zero-norm gaze vector has cosine similarity 0
with everything (no gaze evidence); a class that none of the K neighbours has gets 0 in
all three terms (the indicator products of the equations are then all zero); a missing
or muted exemplar, and a NaN score, count as score 0 (no match).  When every class's
MAP product is 0 the argmax takes the class with the largest prior (ties: lowest index).
"""
from __future__ import annotations

import numpy as np

from ..constants import N_CLASSES

TERMS = ("gaze", "hand", "prior")


def _labels(y_nb, n_classes: int) -> np.ndarray:
    y_nb = np.asarray(y_nb)
    if y_nb.ndim != 2:
        raise ValueError(f"neighbour labels must be (N, K), got {y_nb.shape}")
    if y_nb.size and (y_nb.min() < 0 or y_nb.max() >= n_classes):
        raise ValueError(f"neighbour labels must lie in 0..{n_classes - 1}, got {y_nb.min()}..{y_nb.max()}")
    return y_nb


def _onehot(y_nb: np.ndarray, n_classes: int) -> np.ndarray:
    """(N, K, C) bool: neighbour i of query n has class c."""
    return y_nb[..., None] == np.arange(n_classes)


def unit_rows(H) -> np.ndarray:
    """Rows scaled to unit L2 norm, (n, D); zero (or non-finite) rows stay all zero."""
    H = np.asarray(H, dtype=np.float64)
    H = np.where(np.isfinite(H), H, 0.0)
    nrm = np.linalg.norm(H, axis=-1, keepdims=True)
    return np.divide(H, nrm, out=np.zeros_like(H), where=nrm > 0)


def gaze_similarity(h_query, h_train, idx, chunk: int = 2048) -> np.ndarray:
    """Cosine similarity (N, K) of each query's gaze vector with its neighbours' vectors.

    ``h_query`` (N, D), ``h_train`` (n, D), ``idx`` (N, K) rows of ``h_train``.  A zero-
    norm vector on either side gives similarity 0.  Computed as one matrix product per
    chunk of queries against the (small) train set, then gathered.
    """
    qn, tn = unit_rows(h_query), unit_rows(h_train)
    idx = np.asarray(idx)
    if qn.ndim != 2 or tn.ndim != 2 or qn.shape[1] != tn.shape[1]:
        raise ValueError(f"gaze features must be (N, D) and (n, D), got {qn.shape} and {tn.shape}")
    if idx.shape[0] != len(qn):
        raise ValueError(f"idx has {idx.shape[0]} rows for {len(qn)} query gaze vectors")
    out = np.empty(idx.shape, dtype=np.float64)
    if len(qn) > 8:  # many queries: one product against the whole (small) train set, then gather
        for s in range(0, len(qn), chunk):
            sim = qn[s:s + chunk] @ tn.T
            out[s:s + chunk] = np.take_along_axis(sim, idx[s:s + chunk], axis=1)
    else:
        for s in range(0, len(qn), chunk):
            out[s:s + chunk] = np.einsum("nd,nkd->nk", qn[s:s + chunk], tn[idx[s:s + chunk]])
    return out


def gaze_evidence(sim, y_nb, n_classes: int = N_CLASSES) -> np.ndarray:
    """Eq. 7: ``G[n, c] = max_i sim[n, i] * 1[y_nb[n, i] = c]``, (N, C).

    ``sim`` (N, K) cosine similarities, ``y_nb`` (N, K) neighbour classes.  Taken
    literally: the max runs over all K products, so a class absent from the neighbours
    scores 0 (and a same-class similarity below 0 cannot beat the zeros of the other
    classes' neighbours).
    """
    y_nb = _labels(y_nb, n_classes)
    sim = np.asarray(sim, dtype=np.float64)
    if sim.shape != y_nb.shape:
        raise ValueError(f"gaze similarities {sim.shape} and neighbour labels {y_nb.shape} differ")
    if y_nb.shape[1] == 0:
        return np.zeros((len(y_nb), n_classes))
    return (sim[..., None] * _onehot(y_nb, n_classes)).max(axis=1)


def hand_evidence(p_right, p_left, phone_right, phone_left, y_nb, n_classes: int = N_CLASSES) -> np.ndarray:
    """Eq. 8, (N, C).

    ``p_right``, ``p_left`` (N, K): calibrated score of neighbour i's right (left) hand
    exemplar on the query's right (left) hand window (NaN -> 0).  ``phone_right``,
    ``phone_left`` (N, K) bool: that exemplar's object is a cellphone.  ``y_nb`` (N, K).

    Class 0: the smaller of the best left and the best right score among class-0
    neighbours (both hands must resemble the hands of some pedestrian not using a
    phone).  Classes 1, 2: the best, over neighbours of that class, of the summed
    scores of their cellphone-holding hands.
    """
    y_nb = _labels(y_nb, n_classes)
    pr = np.nan_to_num(np.asarray(p_right, dtype=np.float64), nan=0.0)
    pl = np.nan_to_num(np.asarray(p_left, dtype=np.float64), nan=0.0)
    for name, a in (("p_right", pr), ("p_left", pl), ("phone_right", phone_right), ("phone_left", phone_left)):
        if np.shape(a) != y_nb.shape:
            raise ValueError(f"hand_evidence: {name} is {np.shape(a)}, expected {y_nb.shape}")
    out = np.zeros((len(y_nb), n_classes))
    if y_nb.shape[1] == 0:
        return out
    oh = _onehot(y_nb, n_classes)  # (N, K, C)
    is0 = oh[..., 0]
    out[:, 0] = np.minimum((pl * is0).max(axis=1), (pr * is0).max(axis=1))
    phone_sum = pl * np.asarray(phone_left, bool) + pr * np.asarray(phone_right, bool)  # (N, K)
    if n_classes > 1:
        out[:, 1:] = (phone_sum[..., None] * oh[..., 1:]).max(axis=1)
    return out


def prior_evidence(y_nb, n_classes: int = N_CLASSES) -> np.ndarray:
    """Eq. 9: fraction of the K neighbours in each class, (N, C); rows sum to 1."""
    y_nb = _labels(y_nb, n_classes)
    K = y_nb.shape[1]
    if K == 0:
        raise ValueError("prior_evidence: a query has no neighbours (K = 0)")
    counts = _onehot(y_nb, n_classes).sum(axis=1)
    return counts / float(K)


def map_decision(terms: dict[str, np.ndarray], use=TERMS) -> np.ndarray:
    """Eq. 10: argmax over classes of the product of the chosen terms, (N,) int.

    ``terms`` maps "gaze", "hand", "prior" to (N, C) arrays; ``use`` picks which enter
    the product.  Rows whose products are all 0 fall back to the prior's argmax (or
    class 0 when the prior is not used).
    """
    use = tuple(use)
    if not use:
        raise ValueError("map_decision: choose at least one of " + ", ".join(TERMS))
    prod = np.ones_like(np.asarray(terms[use[0]], dtype=np.float64))
    for t in use:
        prod = prod * np.asarray(terms[t], dtype=np.float64)
    pred = prod.argmax(axis=1)
    dead = ~(prod > 0).any(axis=1)
    if dead.any():
        pred[dead] = np.asarray(terms["prior"])[dead].argmax(axis=1) if "prior" in terms else 0
    return pred


def map_posterior(terms: dict[str, np.ndarray], use=TERMS) -> np.ndarray:
    """The product of eq. 6 normalised over classes, (N, C) (uniform where all are 0)."""
    prod = np.ones_like(np.asarray(terms[tuple(use)[0]], dtype=np.float64))
    for t in use:
        prod = prod * np.asarray(terms[t], dtype=np.float64)
    s = prod.sum(axis=1, keepdims=True)
    return np.divide(prod, s, out=np.full_like(prod, 1.0 / prod.shape[1]), where=s > 0)


def evidence_loop(h_query, h_nb, y_nb, p_right, p_left, phone_right, phone_left, n_classes: int = N_CLASSES):
    """Reference implementation of eqs. 7-9 for ONE query as plain Python loops over its
    neighbours (for tests and for the speed comparison; use the batched functions).

    ``h_query`` (D,), ``h_nb`` (K, D), the others (K,).  Returns (gaze, hand, prior),
    each a list of ``n_classes`` floats.
    """
    K = len(y_nb)
    nq = float(np.sqrt(np.dot(h_query, h_query)))
    gaze, hand, prior = [-np.inf] * n_classes, [0.0] * n_classes, [0.0] * n_classes
    best_l0 = best_r0 = 0.0
    for i in range(K):
        ni = float(np.sqrt(np.dot(h_nb[i], h_nb[i])))
        s = float(np.dot(h_query, h_nb[i])) / (nq * ni) if nq > 0 and ni > 0 else 0.0
        c = int(y_nb[i])
        prior[c] += 1.0 / K
        for k in range(n_classes):
            gaze[k] = max(gaze[k], s if k == c else 0.0)
        if c == 0:
            best_l0, best_r0 = max(best_l0, float(p_left[i])), max(best_r0, float(p_right[i]))
        else:
            v = float(p_left[i]) * bool(phone_left[i]) + float(p_right[i]) * bool(phone_right[i])
            hand[c] = max(hand[c], v)
    hand[0] = min(best_l0, best_r0)
    return gaze, hand, prior
