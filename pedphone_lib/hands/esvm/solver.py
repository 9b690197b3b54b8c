"""The batched squared-hinge SVMs of every exemplar: a primal Newton method on the
representer coefficients (the ensemble's module docstring gives the objective)."""
from __future__ import annotations

import contextlib

import numpy as np


@contextlib.contextmanager
def few_threads(torch, dev, n: int = 1):
    """Run a stretch of small tensor operations on ``n`` CPU threads, then restore."""
    if dev.type != "cpu":
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(max(1, min(n, old)))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def solve_svms(ens, pos, pool, cache, beta0, live):
    """Batched squared-hinge SVMs on each exemplar's positives + cached negatives.

    Returns W (E, D), b (E,), beta (E, n), objective (E,), Newton steps taken."""
    torch, dev = ens._torch()
    E, P, D = pos.shape
    Kc = cache.shape[1]
    n = P + Kc
    lam, s2 = ens.lam, ens.bias_scale ** 2
    W = np.zeros((E, D), dtype=np.float32)
    b = np.zeros(E)
    beta_out = np.zeros((E, n))
    obj_out = np.zeros(E)
    steps_max = 0
    f64 = torch.float64
    Pt = torch.from_numpy(pool).to(dev)
    y = torch.cat([torch.ones(P), -torch.ones(Kc)]).to(dev, f64)
    Cv = torch.cat([torch.full((P,), ens.C_pos), torch.full((Kc,), ens.C_neg)]).to(dev, f64)
    ts = torch.tensor([1.0, 0.5, 0.25, 0.125, 0.0], device=dev, dtype=f64)
    for s in range(0, E, ens.chunk):
        es = np.arange(s, min(s + ens.chunk, E))
        m = len(es)
        idx = torch.from_numpy(cache[es]).to(dev)
        present = torch.cat([torch.from_numpy(live[es]).to(dev)[:, None].expand(m, P),
                             (idx >= 0) & torch.from_numpy(live[es]).to(dev)[:, None]], 1)
        Xp = torch.from_numpy(pos[es]).to(dev)                                   # (m, P, D)
        Xn = torch.index_select(Pt, 0, idx.clamp(min=0).reshape(-1)).view(m, Kc, D)   # (m, Kc, D)
        K = torch.empty((m, n, n), dtype=f64, device=dev)
        Kpn = torch.bmm(Xp, Xn.transpose(1, 2))
        K[:, :P, :P] = torch.bmm(Xp, Xp.transpose(1, 2))
        K[:, :P, P:] = Kpn
        K[:, P:, :P] = Kpn.transpose(1, 2)
        K[:, P:, P:] = torch.bmm(Xn, Xn.transpose(1, 2))
        K += s2
        K *= present[:, :, None] & present[:, None, :]
        with few_threads(torch, dev):   # many small ops: thread wake-ups cost more than they save
            beta = torch.from_numpy(beta0[es]).to(dev, f64) * present
            reg = lam / (2.0 * Cv)

            def objective(bt, f):
                viol = torch.clamp(1 - y * f, min=0) * present  # noqa: B023 - called in this iteration only
                return 0.5 * lam * (bt * f).sum(-1) + (Cv * viol ** 2).sum(-1)

            f = (K * beta[:, None, :]).sum(2)
            J = objective(beta, f)
            act = present & (y * f < 1)
            rows = torch.arange(m, device=dev)[:, None]
            for it in range(ens.max_newton):
                # solve on the active set only: move active entries first, cut at the
                # largest active count of the chunk (the rest of each row is padding)
                order = torch.argsort((~act).to(torch.int8), dim=1, stable=True)
                nA = max(int(act.sum(1).max()), 1)
                sel = order[:, :nA]
                a = torch.gather(act, 1, sel).to(f64)
                Ks = K[rows[:, :, None], sel[:, :, None], sel[:, None, :]]
                M = Ks * (a[:, :, None] * a[:, None, :])
                M.diagonal(dim1=1, dim2=2).add_(a * reg[sel] + (1 - a))
                L, info = torch.linalg.cholesky_ex(M)
                if bool((info > 0).any()):
                    M.diagonal(dim1=1, dim2=2).add_(1e-8)
                    L, _ = torch.linalg.cholesky_ex(M)
                bs = torch.cholesky_solve((y[sel] * a)[..., None], L)[..., 0]
                bn = torch.zeros_like(beta).scatter_(1, sel, bs * a)
                d = bn - beta
                Kd = (K * d[:, None, :]).sum(2)
                # backtracking: the best of a few step lengths, per exemplar (f is linear in t)
                Js = torch.stack([objective(beta + t * d, f + t * Kd) for t in ts], 1)
                t_best = ts[Js.argmin(1)][:, None]
                beta = beta + t_best * d
                f = f + t_best * Kd
                J = Js.min(1).values
                new_act = present & (y * f < 1)
                steps_max = max(steps_max, it + 1)
                if bool((new_act == act).all()):
                    break
                act = new_act
        bf = beta.float()
        Wc = torch.bmm(bf[:, None, :P], Xp)[:, 0] + torch.bmm(bf[:, None, P:], Xn)[:, 0]
        W[es] = Wc.cpu().numpy()
        b[es] = (s2 * beta.sum(1)).cpu().numpy()
        beta_out[es] = beta.cpu().numpy()
        obj_out[es] = J.cpu().numpy()
    return W, b, beta_out, obj_out, steps_max
