#!/usr/bin/env python3
"""Experiment (session 26): the gradient of the exact margin as a label. Does giving each
colliding label the direction in which its collision grows let 5e4 exact labels go further?

For a colliding training code z (normalised x = (z - mu) / sd), the margin is m = sqrt(E),
E = sum of PD^2 over its colliding pairs (the PDe-sum of the exact detector; metres). Its
gradient dm/dx = J^T dm/dV: dm/dV by automatic differentiation of the separating-axis depth of
each colliding pair (src/collision/penetration.h: the deepest axis fixed, the rest of the
formula differentiated; the pair set fixed at z), J the decoder's Jacobian by forward
differences (L + 1 decodes per code, step --h in normalised units). No exact label beyond the
training file's is computed for training; --check N exact-checks the first-order boundary on N
codes for the report only. Modes (each beside the labelled loss of unlabelled_geometry.py
--mode none: BCE on the collision bit + W x mean BCE of the contact types, trunk 512,256,256):

  none     the labelled loss alone (the baseline, same seeds)
  sobolev  + --sobolev-weight x mean (1 - cos(d logit / dx, dm / dx)) on the batch's
           colliding codes (double backpropagation)
  pseudo   + --pseudo-weight x BCE of pseudo-labels x - t m g / |g|^2 (g = dm/dx): t in
           --free-steps labelled free (just across the first-order boundary), t in
           --coll-steps labelled colliding (between the code and the boundary); a batch of
           64 pseudo codes beside each labelled batch
  both     sobolev + pseudo

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/margin_gradient.py \
      MODEL_DIR TRAIN.h5 TEST.h5 [--mode sobolev] [--cache DIR] [--check 1000]

TRAIN.h5 must carry contact types (`augment --contacts R`). Needs Debian's python3-torch,
python3-numpy and python3-h5py. Seeds are fixed (--seed varies the network's).

Session 26 (docs/experiments.md, "The gradient of the exact margin as a label"): gradients of
30,882 codes in 657 s on 2 threads; none 91.54% (AUC 0.9740), sobolev 85.56-91.42% (AUC
0.9537-0.9739), colliding pseudo-labels 90.77-91.09% (AUC 0.9730); free pseudo-labels at
t = 1.2-1.5 still collide on 57-90% of the codes (--check). The idea did not help.
"""
import hashlib
import os
import time

import numpy as np
import torch

import lcollision
from recipe import fit, load_typed, noisy_or, prototype_parser, ranking, silu_trunk, test_rates, trunk_options, typed_split


def pair_depths(T1, T2):
    """Separating-axis depth of triangle pairs, differentiable: T1, T2 [P, 3, 3] -> [P]."""
    e1 = torch.stack([T1[:, 1] - T1[:, 0], T1[:, 2] - T1[:, 1], T1[:, 0] - T1[:, 2]], 1)
    e2 = torch.stack([T2[:, 1] - T2[:, 0], T2[:, 2] - T2[:, 1], T2[:, 0] - T2[:, 2]], 1)
    n1 = torch.cross(e1[:, 0], e1[:, 1], dim=1)
    n2 = torch.cross(e2[:, 0], e2[:, 1], dim=1)
    ax = [n1, n2] + [torch.cross(e1[:, i], e2[:, j], dim=1) for i in range(3) for j in range(3)]
    A = torch.stack(ax, 1)  # [P, 11, 3]
    nrm = A.norm(dim=2, keepdim=True)
    scale = (e1.norm(dim=2).max(1).values * e2.norm(dim=2).max(1).values)[:, None]
    ok = nrm[..., 0] > 1e-12 * scale
    U = A / nrm.clamp(min=1e-300)
    p1 = torch.einsum("pak,pvk->pav", U, T1)
    p2 = torch.einsum("pak,pvk->pav", U, T2)
    o = torch.minimum(p1.max(2).values - p2.min(2).values, p2.max(2).values - p1.min(2).values)
    o = torch.where(ok, o, torch.full_like(o, float("inf")))
    a = o.detach().argmin(1)
    return o[torch.arange(len(a)), a].clamp(min=0)


def margin_gradients(space, det, Z, sd, h, batch=16):
    """For codes Z [B, L] (colliding): m = sqrt(E) [B], g = dm/dx [B, L] (x normalised), and the
    largest relative difference between the library's and this depth formula's energies."""
    F = np.asarray(space.faces)
    L = Z.shape[1]
    ms, gs, worst = np.zeros(len(Z)), np.zeros((len(Z), L)), 0.0
    steps = (h * sd).astype(np.float32)
    for b0 in range(0, len(Z), batch):
        Zb = Z[b0:b0 + batch].astype(np.float32)
        B = len(Zb)
        Zs = np.repeat(Zb[:, None, :], L + 1, 1)
        Zs[:, 1:, :] += np.diag(steps)[None]
        hd = (Zs[:, 1:, :] - Zs[:, :1, :]).diagonal(0, 1, 2).astype(np.float64) / sd  # [B, L] in x units
        Vs = space.decode(Zs.reshape(-1, L)).reshape(B, L + 1, -1, 3)
        res = det.check(np.ascontiguousarray(Vs[:, 0]))
        for i, r in enumerate(res):
            if not r.colliding:
                continue
            P = np.asarray(r.pairs)
            V = torch.tensor(Vs[i, 0], requires_grad=True)
            fa, fb = torch.as_tensor(F[P[:, 0]]), torch.as_tensor(F[P[:, 1]])
            d = pair_depths(V[fa], V[fb])
            E = (d * d).sum()
            worst = max(worst, abs(E.item() - r.energy) / max(r.energy, 1e-30))
            m = torch.sqrt(E)
            (gV,) = torch.autograd.grad(m, V)
            gV = gV.numpy()
            dV = (Vs[i, 1:] - Vs[i, :1]) / hd[i][:, None, None]  # [L, #V, 3]
            gs[b0 + i] = np.einsum("lvc,vc->l", dV, gV)
            ms[b0 + i] = m.item()
    return ms, gs, worst


def main():
    ap = prototype_parser(__doc__)
    ap.add_argument("--mode", choices=["none", "sobolev", "pseudo", "both"], default="sobolev")
    ap.add_argument("--h", type=float, default=0.01, help="forward-difference step (normalised units)")
    ap.add_argument("--sobolev-weight", type=float, default=0.1)
    ap.add_argument("--pseudo-weight", type=float, default=1.0)
    ap.add_argument("--free-steps", default="", help="t of the free pseudo-labels (comma-separated; none by default: see --check)")
    ap.add_argument("--coll-steps", default="0.5", help="t of the colliding pseudo-labels (comma-separated)")
    ap.add_argument("--pseudo-max-dist", type=float, default=0.5,
                    help="pseudo-labels only from codes whose first-order distance m/|g| is at most this (x units)")
    ap.add_argument("--sobolev-max-dist", type=float, default=float("inf"),
                    help="the gradient term only on codes whose first-order distance is at most this")
    ap.add_argument("--check", type=int, default=0, help="exact-check the steps on N codes per distance bin (report only)")
    trunk_options(ap, weight=200.0, train_share=0.9)
    ap.add_argument("--cache", default="", help="a folder for the margin gradients")
    ap.add_argument("--threads", type=int, default=1, help="threads of the gradient computation")
    ap.add_argument("--gradients-only", action="store_true")
    ap.add_argument("--seed", type=int, default=0, help="the network's initialisation and batch order")
    a = ap.parse_args()
    torch.set_num_threads(1)
    lcollision.set_threads(a.threads)
    space = lcollision.PoseSpace(a.model)
    det = space.exact_detector()
    R, Ztr, ytr, bits, Zte, yte = load_typed(a.train, a.test)
    tri, types, Y, mu, sd = typed_split(Ztr, bits, a.train_share, a.min_count)
    K = len(types)
    Xtr, Xte = (Ztr - mu) / sd, (Zte - mu) / sd

    # the margin gradients of the colliding training codes (cached)
    crow = tri[ytr[tri] > 0.5]
    key = hashlib.sha1(Ztr[crow].tobytes() + np.float64(a.h).tobytes()).hexdigest()[:12]
    path = os.path.join(a.cache, f"mg_{key}.npz") if a.cache else ""
    t0 = time.time()
    if a.mode == "none" and not a.check and not a.gradients_only and not (path and os.path.exists(path)):
        m, g = np.zeros(len(crow)), np.zeros((len(crow), Ztr.shape[1]))  # not needed
    elif path and os.path.exists(path):
        f = np.load(path)
        m, g = f["m"], f["g"]
    else:
        m, g = np.zeros(len(crow)), np.zeros((len(crow), Ztr.shape[1]))
        worst = 0.0
        for c0 in range(0, len(crow), 2000):
            mc, gc, w = margin_gradients(space, det, Ztr[crow[c0:c0 + 2000]], sd, a.h)
            m[c0:c0 + 2000], g[c0:c0 + 2000] = mc, gc
            worst = max(worst, w)
            el = time.time() - t0
            print(f"gradients {c0 + len(mc)}/{len(crow)} ({el:.0f} s, ETA {el / (c0 + len(mc)) * (len(crow) - c0 - len(mc)):.0f} s); "
                  f"energy agreement worst {worst:.2e}", flush=True)
        if path:
            os.makedirs(a.cache, exist_ok=True)
            np.savez(path + ".tmp.npz", m=m, g=g)
            os.replace(path + ".tmp.npz", path)
    gn = np.linalg.norm(g, axis=1)
    valid = (m > 0) & (gn > 1e-12)
    dist = np.where(valid, m / np.maximum(gn, 1e-30), np.inf)  # first-order distance to the boundary
    print(f"{len(crow)} colliding training codes: margin median {1000 * np.median(m):.1f} mm, "
          f"|g| median {np.median(gn):.4f} m per unit x, first-order distance to the boundary "
          f"m/|g| median {np.median(dist[valid]) if valid.any() else np.nan:.3f} x units ({time.time() - t0:.0f} s)", flush=True)
    if a.gradients_only:
        return
    step = np.zeros_like(g)
    step[valid] = (m[valid] / gn[valid] ** 2)[:, None] * g[valid]  # x - t * step crosses at t = 1
    free_t = [float(t) for t in a.free_steps.split(",") if t]
    coll_t = [float(t) for t in a.coll_steps.split(",") if t]

    near = valid & (dist <= a.pseudo_max_dist)
    print(f"pseudo-label sources (first-order distance <= {a.pseudo_max_dist}): {near.sum()}", flush=True)
    if a.check > 0:
        # the share of x - t m g / |g|^2 that still collides, per bin of the first-order distance
        # (a.check codes per bin; the table of docs/experiments.md with --check 300)
        rng = np.random.default_rng(5)
        for lo, hi in [(0, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 1.0)]:
            sel = np.flatnonzero(valid & (dist > lo) & (dist <= hi))
            if len(sel) == 0:
                continue
            idx = rng.choice(sel, min(a.check, len(sel)), replace=False)
            row = []
            for t in (0.5, 0.8, 1.0, 1.2, 1.5, 2.0, 3.0):
                Zp = ((Xtr[crow[idx]] - t * step[idx]) * sd + mu).astype(np.float32)
                row.append(f"t {t}: {100 * np.asarray(det.collides(space.decode(Zp))).mean():.0f}%")
            print(f"check: m/|g| in ({lo}, {hi}], {len(sel)} codes, {len(idx)} checked, still colliding at "
                  + ", ".join(row), flush=True)

    # pseudo-labelled codes
    Xp, yp = [], []
    for t in free_t:
        Xp.append(Xtr[crow[near]] - t * step[near]); yp.append(np.zeros(near.sum()))
    for t in coll_t:
        Xp.append(Xtr[crow[near]] - t * step[near]); yp.append(np.ones(near.sum()))
    Xp_t = torch.tensor(np.concatenate(Xp), dtype=torch.float32) if Xp else torch.zeros(0, Ztr.shape[1])
    yp_t = torch.tensor(np.concatenate(yp), dtype=torch.float32) if yp else torch.zeros(0)

    # per training row: its gradient target (colliding rows with a valid gradient)
    G = np.zeros_like(Xtr, dtype=np.float32)
    has = np.zeros(len(Xtr), bool)
    sob_rows = valid & (dist <= a.sobolev_max_dist)
    G[crow[sob_rows]] = g[sob_rows] / gn[sob_rows][:, None]
    has[crow[sob_rows]] = True
    G_t, has_t = torch.tensor(G), torch.tensor(has)

    Xtr_t, Xte_t = torch.tensor(Xtr, dtype=torch.float32), torch.tensor(Xte, dtype=torch.float32)
    ytr_t, Y_t = torch.tensor(ytr), torch.tensor(Y)
    torch.manual_seed(a.seed)
    trunk, width = silu_trunk(Xtr.shape[1], a.trunk)
    head = torch.nn.Linear(width, K + 1)
    gen = torch.Generator().manual_seed(1 + a.seed)

    def forward(X):
        tl = head(trunk(X))
        return noisy_or(tl), tl

    bce = torch.nn.BCEWithLogitsLoss()
    sob = a.mode in ("sobolev", "both")
    pse = a.mode in ("pseudo", "both") and len(Xp_t) > 0

    def batch_loss(j):
        X = Xtr_t[j]
        hj = has_t[j]
        if sob and hj.any():
            X = X.clone().requires_grad_(True)
        glog, tl = forward(X)
        loss = bce(glog, ytr_t[j]) + a.weight * bce(tl, Y_t[j])
        if sob and hj.any():
            (gx,) = torch.autograd.grad(glog[hj].sum(), X, create_graph=True)
            cos = torch.nn.functional.cosine_similarity(gx[hj], G_t[j][hj], dim=1, eps=1e-8)
            loss = loss + a.sobolev_weight * (1 - cos).mean()
        if pse:
            r = torch.randint(len(Xp_t), (64,), generator=gen)
            loss = loss + a.pseudo_weight * bce(forward(Xp_t[r])[0], yp_t[r])
        return loss

    t0 = time.time()

    def report(epoch):
        p, acc, fp, fn = test_rates(forward, Xte_t, yte)
        # how well the logit's gradient follows the margin's, on 2000 colliding training codes
        rows = torch.as_tensor(np.flatnonzero(has)[:2000])
        X = Xtr_t[rows].clone().requires_grad_(True)
        (gx,) = torch.autograd.grad(forward(X)[0].sum(), X)
        cos = torch.nn.functional.cosine_similarity(gx, G_t[rows], dim=1).mean().item()
        auc, acc2 = ranking(p.numpy(), yte)
        print(f"epoch {epoch}: test {100 * acc:.2f}% fp {100 * fp:.1f}% fn {100 * fn:.1f}% AUC {auc:.4f} "
              f"at fn 2%: {100 * acc2:.2f}%; gradient cos {cos:.3f} ({time.time() - t0:.0f} s)", flush=True)

    fit(list(trunk.parameters()) + list(head.parameters()), tri, a.epochs, batch_loss, report)


if __name__ == "__main__":
    main()
