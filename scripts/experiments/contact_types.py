#!/usr/bin/env python3
"""Experiment (session 12): are *which parts touch* labels worth more than the yes/no bit?

One exact query of a code already finds every intersecting triangle pair; the samples file
keeps only their count. This script re-runs the exact detector on the training codes (the
same queries, no new codes: the label budget is unchanged), maps each pair to a pair of body
regions (R geodesic farthest-point regions of the reference), and trains a plain MLP
(512-256-256 SiLU, AdamW 1e-3, decay 0.1, cosine to 1%, batch 64, a seeded 70% of the file)
on the codes with
  --loss bce    BCE on `colliding` only (the baseline of key_vertex_inputs.py), or
  --loss multi  that plus W x the mean BCE over the K contact types seen >= --min-count times
                in the training split (multi-hot), a shared trunk, or
  --loss or     the global probability as the noisy OR of the K type probabilities and one
                "any other type" output, BCE on it plus W x the per-type BCE.
Prints test accuracy / fp / fn every 5 epochs on TEST.h5 (its `colliding` labels only).

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/contact_types.py \
      MODEL_DIR TRAIN.h5 TEST.h5 [--regions 32] [--loss multi] [--weight 1] [--cache F.npz]

Needs Debian's python3-torch, python3-numpy and python3-h5py. Seeds are fixed.
"""
import argparse
import heapq
import sys
import time

import h5py
import numpy as np
import torch

import lcollision
from recipe import fit, rates


def geodesic_regions(ref, faces, n):
    """Vertex -> region (0..n-1): geodesic farthest-point seeds, then the nearest seed."""
    nv = len(ref)
    nbr = [[] for _ in range(nv)]
    for f in faces:
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            w = float(np.linalg.norm(ref[a] - ref[b]))
            nbr[a].append((b, w))
            nbr[b].append((a, w))

    def dijkstra(src):
        d = np.full(nv, np.inf)
        d[src] = 0
        h = [(0.0, src)]
        while h:
            dv, v = heapq.heappop(h)
            if dv > d[v]:
                continue
            for u, w in nbr[v]:
                if dv + w < d[u]:
                    d[u] = dv + w
                    heapq.heappush(h, (d[u], u))
        return d

    seeds = [0]
    dist = dijkstra(0)
    best = dist.copy()
    lab = np.zeros(nv, np.int64)
    for k in range(1, n):
        s = int(np.argmax(np.where(np.isfinite(best), best, -1)))
        seeds.append(s)
        ds = dijkstra(s)
        closer = ds < best
        lab[closer] = k
        best = np.minimum(best, ds)
    return lab


def contact_sets(space, Z, face_region):
    """Per code: (sorted contact types lo * 1000 + hi, the sum of squared depths of each)."""
    det = space.exact_detector()
    out = []
    for b in range(0, len(Z), 500):
        V = space.decode(Z[b:b + 500]).astype(np.float64)
        for r in det.check(V):
            p = np.asarray(r.pairs, dtype=np.int64).reshape(-1, 2)
            if len(p) == 0:
                out.append((np.zeros(0, np.int64), np.zeros(0)))
                continue
            ra, rb = face_region[p[:, 0]], face_region[p[:, 1]]
            key = np.minimum(ra, rb) * 1000 + np.maximum(ra, rb)
            types, inv = np.unique(key, return_inverse=True)
            out.append((types, np.bincount(inv, weights=np.asarray(r.depths) ** 2)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("train")
    ap.add_argument("test")
    ap.add_argument("--regions", type=int, default=32)
    ap.add_argument("--loss", choices=["bce", "multi", "or"], default="multi")
    ap.add_argument("--weight", type=float, default=1.0)
    ap.add_argument("--min-count", type=int, default=30)
    ap.add_argument("--cache", default="")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--type-depth-weight", type=float, default=0.0,
                    help="also regress each type's depth norm (sqrt of its pairs' summed squared "
                         "depths; 0 without contact) in units of its mean where nonzero, MSE")
    ap.add_argument("--domain-weight", type=float, default=0.0,
                    help="also regress the per-domain energies (in units of their mean over the "
                         "colliding training samples, MSE) with this weight, as the paper's L_PD")
    a = ap.parse_args()
    torch.set_num_threads(1)
    lcollision.set_threads(1)
    space = lcollision.PoseSpace(a.model)
    h = h5py.File(a.train, "r")
    Ztr, ytr = h["zall"][:], h["colliding"][:].astype(np.float32)
    Dtr = h["domain_energy"][:].astype(np.float32)
    h = h5py.File(a.test, "r")
    Zte, yte = h["zall"][:], h["colliding"][:].astype(np.float32)
    t = time.time()
    faces = np.asarray(space.faces)
    try:
        c = np.load(a.cache, allow_pickle=True)
        sets = list(zip(c["types"], c["energies"]))
        assert int(c["regions"]) == a.regions
    except (FileNotFoundError, ValueError, AssertionError):
        vreg = geodesic_regions(np.asarray(space.reference), faces, a.regions)
        sets = contact_sets(space, Ztr, vreg[faces[:, 0]])
        if a.cache:
            np.savez(a.cache, types=np.array([t for t, _ in sets], dtype=object),
                     energies=np.array([e for _, e in sets], dtype=object), regions=a.regions)
    agree = np.mean([(len(s[0]) > 0) == (y > 0.5) for s, y in zip(sets, ytr)])
    print(f"contact sets in {time.time() - t:.0f} s; agree with the file's labels: {agree:.5f}", flush=True)

    ntr = int(0.7 * len(Ztr))
    tri = np.random.default_rng(0).permutation(len(Ztr))[:ntr]
    counts = {}
    for i in tri:
        for k in sets[i][0]:
            counts[k] = counts.get(k, 0) + 1
    types = sorted(k for k, n in counts.items() if n >= a.min_count)
    col = {k: j for j, k in enumerate(types)}
    K = len(types)
    Y = np.zeros((len(Ztr), K + 1), np.float32)  # last column: any other type
    T = np.zeros((len(Ztr), K + 1), np.float32)  # per-type summed squared depth
    for i, (ts, es) in enumerate(sets):
        for k, e in zip(ts, es):
            Y[i, col.get(k, K)] = 1
            T[i, col.get(k, K)] += e
    T = np.sqrt(T)
    T /= T[tri][T[tri] > 0].mean()
    per = Y[tri].sum(1)
    print(f"{K} contact types (>= {a.min_count} of {ntr}); other-type share {Y[tri, K].mean():.4f}; "
          f"types per colliding sample mean {per[per > 0].mean():.2f}", flush=True)

    mu, sd = Ztr[tri].mean(0), Ztr[tri].std(0) + 1e-8
    Xtr, Xte = torch.tensor((Ztr - mu) / sd), torch.tensor((Zte - mu) / sd)
    ytr_t, yte_t, Y_t = torch.tensor(ytr), torch.tensor(yte), torch.tensor(Y)
    torch.manual_seed(0)
    trunk = torch.nn.Sequential(torch.nn.Linear(Xtr.shape[1], 512), torch.nn.SiLU(),
                                torch.nn.Linear(512, 256), torch.nn.SiLU(),
                                torch.nn.Linear(256, 256), torch.nn.SiLU())
    D = Dtr.shape[1]
    dscale = Dtr[tri][ytr[tri] > 0.5].sum(1).mean() / D
    D_t = torch.tensor(Dtr / dscale)
    T_t = torch.tensor(T)
    head = torch.nn.Linear(256, 1 + K + 1 + D + K + 1)
    params = list(trunk.parameters()) + list(head.parameters())

    def forward(X):
        o = head(trunk(X))
        g, types_logit = o[:, 0], o[:, 1:K + 2]
        if a.loss == "or":  # log P(no contact) = sum log(1 - p_k)
            log_free = torch.nn.functional.logsigmoid(-types_logit).sum(1)
            # logit of 1 - exp(log_free), stable
            g = torch.log(-torch.expm1(log_free.clamp(max=-1e-6))) - log_free
        return g, types_logit, o[:, K + 2:K + 2 + D], o[:, K + 2 + D:]

    bce = torch.nn.BCEWithLogitsLoss()

    def batch_loss(j):
        g, tl, de, td = forward(Xtr[j])
        loss = bce(g, ytr_t[j])
        if a.loss != "bce":
            loss = loss + a.weight * bce(tl, Y_t[j])
        if a.domain_weight > 0:
            loss = loss + a.domain_weight * ((de - D_t[j]) ** 2).mean()
        if a.type_depth_weight > 0:
            loss = loss + a.type_depth_weight * ((td - T_t[j]) ** 2).mean()
        return loss

    def report(epoch):
        with torch.no_grad():
            p = torch.sigmoid(forward(Xte)[0])
        acc, fp, fn = rates(p, yte_t > 0.5)
        print(f"{a.loss} w={a.weight} dw={a.domain_weight} tdw={a.type_depth_weight} R={a.regions} epoch {epoch}: test classify {acc:.4f} "
              f"fp {fp:.3f} fn {fn:.3f} ({time.time() - t:.0f} s)", flush=True)

    fit(params, tri, a.epochs, batch_loss, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
