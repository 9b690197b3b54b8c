"""Hard-negative mining: the pool that negatives come from, and the rounds that grow each
exemplar's bounded cache of its highest-scoring admissible negatives."""
from __future__ import annotations

import time

import numpy as np

from .errors import ESVMError, MuteReason
from .features import HandFeatures
from .solver import solve_svms


def negative_pool(ens, feats: HandFeatures, objects, is_cal):
    """The windows hard negatives are mined from.

    Hand windows (the window and its centred rescalings by ``pool_scales``) of the pedestrians outside the
    calibration part, and every valid background window.  Returns (pool (M, D) float32,
    label (M,) object id or -1 for background, owner (M,) pedestrian, is_hand (M,)).
    A pool window is an admissible negative of exemplar e when it is background, or a
    hand of another pedestrian holding a different object than e's.
    """
    objects = np.asarray(objects)
    N = len(feats)
    off = ens.offsets
    scales = tuple(float(s) for s in ens.pool_scales)
    pool_off = np.flatnonzero((off[:, 0] == 0) & (off[:, 1] == 0) & np.isin(off[:, 2], scales))
    mine = np.flatnonzero(~np.asarray(is_cal, bool))
    hv = feats.cand_valid[mine][:, :, pool_off]                         # (Nm, 2, c)
    hf = feats.cand[mine][:, :, pool_off]                               # (Nm, 2, c, D)
    hand_owner = np.broadcast_to(mine[:, None, None], hv.shape)[hv]
    hand_label = np.broadcast_to(objects[mine][:, :, None], hv.shape)[hv]
    bgv = feats.bg_valid
    pool = np.concatenate([hf[hv], feats.bg[bgv]]).astype(np.float32)
    label = np.concatenate([hand_label, np.full(bgv.sum(), -1)]).astype(np.int64)
    owner = np.concatenate([hand_owner, np.broadcast_to(np.arange(N)[:, None], bgv.shape)[bgv]])
    is_hand = np.concatenate([np.ones(len(hand_label), bool), np.zeros(bgv.sum(), bool)])
    return pool, label, owner, is_hand


def mine_templates(ens, feats: HandFeatures, objects, is_cal, reason: np.ndarray):
    """Every exemplar's template by rounds of hard-negative mining and SVM training.

    ``reason`` (E,) mute reasons so far (marked here: no admissible negative); ``is_cal``
    (N,) the pedestrians kept out of the pool for calibration.  Returns (W (E, D) float32,
    bias (E,), cache (E, K) pool rows, mining log (one dict per round), pool size)."""
    torch, dev = ens._torch()
    E = len(reason)
    pool, pool_label, pool_owner, pool_is_hand = negative_pool(ens, feats, objects, is_cal)
    if len(pool) == 0:
        raise ESVMError("the negative pool is empty: no hand or background windows could be cut "
                        "from the training images")

    Pt = torch.from_numpy(pool).to(dev)
    pos = feats.pos.reshape(E, -1, ens.D)
    P = pos.shape[1]
    Kc = int(min(ens.cache_size, len(pool)))
    Kn = int(max(1, min(ens.new_per_round, Kc)))
    lab_t = torch.from_numpy(pool_label).to(dev)
    own_t = torch.from_numpy(pool_owner).to(dev)
    hand_t = torch.from_numpy(pool_is_hand).to(dev)

    def admissible(es):
        """(len(es), Npool) bool: negatives exemplar es may use."""
        o = torch.from_numpy(ens.exemplar_object_[es]).to(dev)[:, None]
        p = torch.from_numpy(ens.exemplar_ped_[es]).to(dev)[:, None]
        return (~hand_t[None]) | ((lab_t[None] != o) & (own_t[None] != p))

    ninf = torch.tensor(-np.inf, device=dev)

    def pool_scores(es, Wr, br):
        """(len(es), Npool) scores of templates ``Wr``, ``br`` on the pool; -inf where inadmissible."""
        sc = torch.from_numpy(Wr[es]).to(dev) @ Pt.T + torch.from_numpy(br[es]).to(dev)[:, None].float()
        return torch.where(admissible(es), sc, ninf)

    n_adm = np.zeros(E, dtype=np.int64)
    for s in range(0, E, ens.chunk):
        es = np.arange(s, min(s + ens.chunk, E))
        n_adm[es] = admissible(es).sum(1).cpu().numpy()
    reason[(reason == 0) & (n_adm == 0)] = MuteReason.NO_NEGATIVES

    W = np.zeros((E, ens.D), dtype=np.float32)
    bias = np.zeros(E, dtype=np.float64)
    # round 0 template: the exemplar minus the pool mean (a plain matching template)
    W0 = (pos[:, 0] - pool.mean(0)).astype(np.float32)
    cache = np.full((E, Kc), -1, dtype=np.int64)
    beta = np.zeros((E, P + Kc))
    mining_log = []
    for rnd in range(ens.rounds + 1):
        t_r = time.perf_counter()
        Wr, br = (W0, np.zeros(E)) if rnd == 0 else (W, bias)
        new_cache = np.full_like(cache, -1)
        n_viol = np.zeros(E, dtype=np.int64)
        n_new = np.zeros(E, dtype=np.int64)
        for s in range(0, E, ens.chunk):
            es = np.arange(s, min(s + ens.chunk, E))
            sc = pool_scores(es, Wr, br)
            n_viol[es] = (sc > -1).sum(1).cpu().numpy()
            old = torch.from_numpy(cache[es]).to(dev)
            old_sc = torch.where(old >= 0, torch.gather(sc, 1, old.clamp(min=0)), ninf)
            if rnd > 0:  # keep support vectors (margin violators) of the old cache
                old_sc = torch.where(old_sc > -1, old_sc, ninf)
            # the hardest pool windows not yet cached; after round 0 only violators
            if rnd > 0:   # padding slots (-1) point at an extra dummy column
                ext = torch.cat([sc, torch.full_like(sc[:, :1], -np.inf)], 1)
                slot = torch.where(old >= 0, old, torch.full_like(old, sc.shape[1]))
                fresh = ext.scatter(1, slot, float("-inf"))[:, :-1]
            else:
                fresh = sc
            top = torch.topk(fresh, min(Kn, fresh.shape[1]), dim=1)
            new_sc = top.values if rnd == 0 else torch.where(top.values > -1, top.values, ninf)
            both_i = torch.cat([old, top.indices], 1)
            both_s = torch.cat([old_sc, new_sc], 1)
            keep = torch.topk(both_s, Kc, dim=1)
            idx = torch.gather(both_i, 1, keep.indices)
            idx = torch.where(torch.isfinite(keep.values), idx, torch.full_like(idx, -1))
            new_cache[es] = idx.cpu().numpy()
            n_new[es] = ((keep.indices >= Kc) & torch.isfinite(keep.values)).sum(1).cpu().numpy()
        new_cache[reason > 0] = -1
        n_new[reason > 0] = 0
        # warm start: keep the coefficients of negatives that stay in the cache
        new_beta = np.zeros_like(beta)
        if rnd > 0:
            new_beta[:, :P] = beta[:, :P]
            same = (cache[:, :, None] == new_cache[:, None, :]) & (cache[:, :, None] >= 0)
            e_i, old_j, new_j = np.nonzero(same)
            new_beta[e_i, P + new_j] = beta[e_i, P + old_j]
        cache, beta = new_cache, new_beta
        W, bias, beta, obj, n_newton = solve_svms(ens, pos, pool, cache, beta, reason == 0)
        live = reason == 0
        mining_log.append({
            "round": rnd, "seconds": time.perf_counter() - t_r,
            "mean_new_negatives": float(n_new[live].mean()) if live.any() else 0.0,
            "exemplars_with_new": int((n_new[live] > 0).sum()),
            "mean_violators_in_pool": float(n_viol[live].mean()) if live.any() else 0.0,
            "mean_objective": float(obj[live].mean()) if live.any() else 0.0,
            "newton_steps": int(n_newton),
        })
        if rnd > 0 and not (n_new[live] > 0).any():
            break
    # what the mining leaves: pool windows the final SVMs still score above the margin
    n_after = np.zeros(E, dtype=np.int64)
    for s in range(0, E, ens.chunk):
        es = np.arange(s, min(s + ens.chunk, E))
        n_after[es] = (pool_scores(es, W, bias) > -1).sum(1).cpu().numpy()
    live = reason == 0
    mining_log[-1]["mean_violators_after"] = float(n_after[live].mean()) if live.any() else 0.0
    return W.astype(np.float32), bias, cache, mining_log, len(pool)
