#!/usr/bin/env python3
"""Experiment (session 27): is each contact type decided by the relative pose of its two regions?

A contact type is a pair (a, b) of the R geodesic regions of `augment --contacts R`. For rigid
parts, whether a and b intersect depends only on the rigid motion of b in a's frame: six
numbers, not the 50 of the code. The script decodes every code, fits each region's rigid
motion to the reference (Kabsch: rotation R_r, centroid c_r, and the RMS residual of the fit
over the region's extent, its non-rigid part), and gives each type (a, b) the features
  R_a^T R_b (9), (R_a^T (c_b - c_a) - (cref_b - cref_a)) / extent (3), res_a, res_b (2),
and with --zdist the type's coarse key-vertex distance of type_masks.py (1). Detectors:
  --arch trunk   the baseline: a shared SiLU trunk on the codes, one logit per type and
                 their noisy OR (type_masks.py --arch trunk)
  --arch pose    the trunk plus, per type, a small MLP (--hidden) on the type's own features,
                 its logit added to the trunk's for that type
  --arch global  the trunk on the codes and every region's motion in region 0's frame
                 (R x 12 inputs), no per-type heads
The decode costs a query the time of one decode (SCAPE ~0.33 ms), so these are detectors of
the decoded mesh, not of the code alone. Same recipe and split as the other prototypes
(recipe.py); prints test accuracy / fp / fn, AUC and the accuracy at fn 2% every 5 epochs.
Measured (docs/experiments.md): trunk 91.54%, pose 92.40%, pose --zdist 92.88% (seed 1:
92.73%), global 90.25% at 5e4 labels; trunk 93.88%, pose --zdist 94.52% at 2e5.

  PYTHONPATH=build/python:scripts/experiments /usr/bin/python3 \
      scripts/experiments/relative_pose.py MODEL_DIR TRAIN.h5 TEST.h5 --arch pose [--cache DIR]

TRAIN.h5 must carry contact types (`augment --contacts R`). Seeds are fixed.
"""
import hashlib
import time

import numpy as np
import torch

import lcollision
from contact_types import geodesic_regions
from key_vertex_inputs import farthest_points
from recipe import cached_array, fit, load_typed, noisy_or, prototype_parser, ranking, rates, silu_trunk, trunk_options, typed_split
from type_masks import region_distances


def region_motions(space, Z, vreg, R, block=500):
    """[N, R, 13] float32 per code and region: rotation (9, row-major), centroid (3, mesh
    units) and the RMS residual of the rigid fit over the region's reference radius (1)."""
    ref = np.asarray(space.reference, np.float64)
    members = [np.flatnonzero(vreg == r) for r in range(R)]
    P = [ref[m] - ref[m].mean(0) for m in members]
    radius = [np.sqrt((p ** 2).sum(1).mean()) for p in P]
    out = np.empty((len(Z), R, 13), np.float32)
    for b in range(0, len(Z), block):
        V = space.decode(Z[b:b + block]).astype(np.float64)
        for r, m in enumerate(members):
            Q = V[:, m]
            c = Q.mean(1)
            Qc = Q - c[:, None]
            H = np.einsum("vi,bvj->bij", P[r], Qc)  # sum p q^T
            U, _, Vt = np.linalg.svd(H)
            d = np.sign(np.linalg.det(np.einsum("bji,bkj->bik", Vt, U)))
            D = np.ones((len(Q), 3))
            D[:, 2] = d
            Rot = np.einsum("bji,bj,bkj->bik", Vt, D, U)  # V diag(1,1,d) U^T: q ~ R p
            res = Qc - np.einsum("bij,vj->bvi", Rot, P[r])
            out[b:b + len(Q), r, :9] = Rot.reshape(len(Q), 9)
            out[b:b + len(Q), r, 9:12] = c
            out[b:b + len(Q), r, 12] = np.sqrt((res ** 2).sum(2).mean(1)) / radius[r]
    return out


class TypeHeads(torch.nn.Module):
    """K small MLPs, MLP k on its own features X [B, K, F] -> logits [B, K]."""

    def __init__(self, K, F, h1, h2):
        super().__init__()
        self.w1 = torch.nn.Parameter(torch.randn(K, F, h1) / np.sqrt(F))
        self.b1 = torch.nn.Parameter(torch.zeros(K, h1))
        self.w2 = torch.nn.Parameter(torch.randn(K, h1, h2) / np.sqrt(h1))
        self.b2 = torch.nn.Parameter(torch.zeros(K, h2))
        self.w3 = torch.nn.Parameter(torch.zeros(K, h2))
        self.b3 = torch.nn.Parameter(torch.zeros(K))

    def forward(self, X):
        h = torch.nn.functional.silu(torch.einsum("bkf,kfh->bkh", X, self.w1) + self.b1)
        h = torch.nn.functional.silu(torch.einsum("bkh,khg->bkg", h, self.w2) + self.b2)
        return torch.einsum("bkg,kg->bk", h, self.w3) + self.b3


def main():
    ap = prototype_parser(__doc__)
    ap.add_argument("--arch", choices=["trunk", "pose", "global"], default="pose")
    ap.add_argument("--hidden", default="32,16")
    ap.add_argument("--zdist", action="store_true", help="add the coarse key-vertex distance per type")
    ap.add_argument("--keys", type=int, default=256)
    ap.add_argument("--cache", default="")
    ap.add_argument("--seed", type=int, default=0)
    trunk_options(ap, weight=200, train_share=0.9)
    a = ap.parse_args()
    torch.set_num_threads(1)
    lcollision.set_threads(1)
    space = lcollision.PoseSpace(a.model)
    R, Ztr, ytr, bits, Zte, yte = load_typed(a.train, a.test)
    tri, types, Y, mu, sd = typed_split(Ztr, bits, a.train_share, a.min_count)
    K = len(types)
    vreg = geodesic_regions(np.asarray(space.reference), np.asarray(space.faces), R)
    key = lambda Z: hashlib.sha1(Z.tobytes()).hexdigest()[:12]
    if a.arch != "trunk":  # the baseline needs no decode
        Mtr, Mte = (cached_array(a.cache, f"motion_R{R}_{key(Z)}.npy", lambda Z=Z: region_motions(space, Z, vreg, R))
                    for Z in (Ztr, Zte))
    extent = float(np.linalg.norm(np.ptp(np.asarray(space.reference), 0)))
    ia, ib = np.triu_indices(R)
    ta, tb = ia[types], ib[types]  # the kept types' regions; the "other" output has no head

    cref = np.stack([np.asarray(space.reference)[vreg == r].mean(0) for r in range(R)])

    def type_features(M, D):
        """[n, R, 13] motions (and [n, T] key distances or None) -> [n, K, F] float32 per-type
        features, unnormalised."""
        Ra = M[:, ta, :9].reshape(-1, K, 3, 3)
        Rb = M[:, tb, :9].reshape(-1, K, 3, 3)
        rel = np.einsum("nkji,nkjl->nkil", Ra, Rb).reshape(-1, K, 9)
        dc = M[:, tb, 9:12] - M[:, ta, 9:12]
        t = (np.einsum("nkji,nkj->nki", Ra, dc) - (cref[tb] - cref[ta])[None]) / extent
        parts = [rel, t, M[:, ta, 12:13], M[:, tb, 12:13]] + ([D[:, types, None]] if D is not None else [])
        return np.concatenate(parts, 2).astype(np.float32)

    Xtr, Xte = (Ztr - mu) / sd, (Zte - mu) / sd
    Ttr = Tte = None  # per-type features [n, K, F] (--arch pose)
    if a.arch == "pose":
        Dtr = Dte = None
        if a.zdist:
            keys = farthest_points(np.asarray(space.reference), a.keys)
            Dtr, Dte = (cached_array(a.cache, f"zdist_k{a.keys}_{key(Z)}.npy",
                                     lambda Z=Z: region_distances(space, Z, keys, vreg, R)) for Z in (Ztr, Zte))
        # Made chunk by chunk into one array per set (2e5 codes x 385 types x 15 features: 4.6 GB;
        # whole-array numpy steps would need several times that); normalised by their mean and
        # deviation over the training rows, accumulated in float64.
        s1 = s2 = 0.0
        for c in range(0, len(tri), 10000):
            rows = tri[c:c + 10000]
            T = type_features(Mtr[rows], Dtr[rows] if Dtr is not None else None).astype(np.float64)
            s1, s2 = s1 + T.sum(0), s2 + (T ** 2).sum(0)
        fm = s1 / len(tri)
        fs = np.sqrt(np.maximum(s2 / len(tri) - fm ** 2, 0)) + 1e-6

        def normalised(M, D):
            out = np.empty((len(M), K, fm.shape[1]), np.float32)
            for c in range(0, len(M), 10000):
                T = type_features(M[c:c + 10000], D[c:c + 10000] if D is not None else None)
                out[c:c + 10000] = (T - fm) / fs
            return torch.from_numpy(out)

        Ttr, Tte = normalised(Mtr, Dtr), normalised(Mte, Dte)
    elif a.arch == "global":
        def frame0(M):
            R0 = M[:, 0, :9].reshape(-1, 1, 3, 3)
            Rr = M[:, :, :9].reshape(-1, R, 3, 3)
            rel = np.einsum("nkji,nkjl->nkil", np.broadcast_to(R0, Rr.shape), Rr).reshape(-1, R * 9)
            t = np.einsum("nkji,nkj->nki", np.broadcast_to(R0, Rr.shape), M[:, :, 9:12] - M[:, :1, 9:12])
            return np.concatenate([rel, t.reshape(-1, R * 3) / extent], 1)
        Gtr, Gte = frame0(Mtr), frame0(Mte)
        gm, gs = Gtr[tri].mean(0), Gtr[tri].std(0) + 1e-6
        Xtr = np.concatenate([Xtr, (Gtr - gm) / gs], 1)
        Xte = np.concatenate([Xte, (Gte - gm) / gs], 1)
    Xtr, Xte = torch.tensor(Xtr, dtype=torch.float32), torch.tensor(Xte, dtype=torch.float32)
    ytr_t, Y_t = torch.tensor(ytr), torch.tensor(Y)

    torch.manual_seed(a.seed)
    trunk, width = silu_trunk(Xtr.shape[1], a.trunk)
    mods = torch.nn.ModuleDict({"trunk": torch.nn.Sequential(trunk, torch.nn.Linear(width, K + 1))})
    if a.arch == "pose":
        h1, h2 = (int(x) for x in a.hidden.split(","))
        mods["heads"] = TypeHeads(K, len(fm[0]), h1, h2)
    print(f"{K} types, arch {a.arch}: {sum(p.numel() for p in mods.parameters())} parameters, "
          f"{Xtr.shape[1]} code inputs" + (f", {len(fm[0])} features per type" if Ttr is not None else ""),
          flush=True)

    def forward(X, T=None):
        tl = mods["trunk"](X)
        if T is not None:
            tl = tl + torch.nn.functional.pad(mods["heads"](T), (0, 1))
        return noisy_or(tl), tl

    bce = torch.nn.BCEWithLogitsLoss()

    def batch_loss(j):
        g, tl = forward(Xtr[j], Ttr[j] if Ttr is not None else None)
        return bce(g, ytr_t[j]) + a.weight * bce(tl, Y_t[j])

    t0 = time.time()

    def report(epoch):
        mods.eval()
        with torch.no_grad():
            p = torch.cat([torch.sigmoid(forward(Xte[i:i + 2000], Tte[i:i + 2000] if Tte is not None else None)[0])
                           for i in range(0, len(Xte), 2000)])
        mods.train()
        acc, fp, fn = rates(p, torch.tensor(yte > 0.5))
        auc, acc2 = ranking(p.numpy(), yte)
        print(f"epoch {epoch}: test {100 * acc:.2f}% fp {100 * fp:.1f}% fn {100 * fn:.1f}% AUC {auc:.4f} "
              f"at fn 2%: {100 * acc2:.2f}% ({time.time() - t0:.0f} s)", flush=True)

    fit(list(mods.parameters()), tri, a.epochs, batch_loss, report)


if __name__ == "__main__":
    main()
