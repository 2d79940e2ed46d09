#!/usr/bin/env python3
"""Experiment (session 17): can unlabelled codes teach the detector's trunk geometry, so that
5e4 exact labels go further? No exact collision test is run on them.

Every box code can be decoded without an exact label (SCAPE 0.33 ms against ~3 ms for the
exact detector). For N unlabelled box codes (`PoseSpace.sample_box` with --unlabelled-seed, a
seed used by neither the training nor the test file) and for the training codes, the script
computes type_masks.py's coarse region distances (per contact type of R regions: the smallest
distance between --keys farthest-point-sampled vertices of its two regions; inside one region
the smallest current / reference distance ratio), a summary far too coarse to decide a
collision (SCAPE 256 keys: about 8 per region, spacing ~10 cm). The detector stays a network
on the code alone: the distances are a regression target of a second head on the shared trunk,
never an input.

  --mode joint     each step: the labelled loss of type_masks.py --arch trunk (BCE on the
                   collision bit + W x mean BCE of the contact types, noisy OR) on a batch of
                   64 labelled codes + --aux-weight x MSE of the standardised distances on a
                   batch of --aux-batch codes drawn from the unlabelled and training codes
  --mode pretrain  --pre-epochs over those codes with the MSE alone, then the labelled loss
                   (+ --aux-weight x MSE, 0 to drop it) from the pretrained trunk
  --mode none      the labelled loss alone (type_masks.py --arch trunk, the baseline)

Same recipe as the other prototypes (AdamW 1e-3, decay 0.1, cosine to 1%, batch 64, a seeded
--train-share of the training file, SiLU trunk --trunk). Prints test accuracy / fp / fn every
5 epochs. --cache DIR keeps the decoded distances between runs (one file per 1e5 unlabelled
codes, keyed by keys, seed and first code; one for the training codes).

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/unlabelled_geometry.py \
      MODEL_DIR TRAIN.h5 TEST.h5 [--mode joint] [--unlabelled 200000] [--keys 256]

TRAIN.h5 must carry contact types (`augment --contacts R`). Needs Debian's python3-torch,
python3-numpy and python3-h5py. Seeds are fixed.
"""
import hashlib
import time

import numpy as np
import torch

import lcollision
from contact_types import geodesic_regions
from key_vertex_inputs import farthest_points
from recipe import cached_array, fit, load_typed, noisy_or, prototype_parser, silu_trunk, test_rates, trunk_options, typed_split
from type_masks import region_distances


CHUNK = 100000


def distances_cached(a, space, Ztr, keys, vreg, R):
    """(Zu, Fu, Ftr): the unlabelled codes, their region distances and the training codes'.
    With --cache DIR every 1e5 unlabelled codes are one file (keys, seed, first code), so a
    larger --unlabelled reuses the smaller runs' chunks; the training codes' distances are one
    file keyed by the keys and the file's first codes."""

    def cached(name, fn):
        return cached_array(a.cache, name, fn)

    Zu, Fu = [], []
    lo, hi = (int(x) for x in a.chunks.split(":")) if a.chunks else (0, 1 << 40)
    for first in range(0, a.unlabelled, CHUNK):
        n = min(CHUNK, a.unlabelled - first)
        if not lo <= first // CHUNK < hi:
            continue
        Z = space.sample_box(a.unlabelled_seed, first, n)
        Zu.append(Z)
        Fu.append(cached(f"u_k{a.keys}_s{a.unlabelled_seed}_{first}_{n}.npy",
                         lambda: region_distances(space, Z, keys, vreg, R)))
    fp = hashlib.sha1(Ztr.tobytes()).hexdigest()[:12]
    Ftr = cached(f"t_k{a.keys}_{fp}.npy", lambda: region_distances(space, Ztr, keys, vreg, R))
    return np.concatenate(Zu), np.concatenate(Fu), Ftr


def main():
    ap = prototype_parser(__doc__)
    ap.add_argument("--mode", choices=["joint", "pretrain", "none"], default="joint")
    ap.add_argument("--unlabelled", type=int, default=200000)
    ap.add_argument("--unlabelled-seed", type=int, default=4242)
    ap.add_argument("--keys", type=int, default=256)
    ap.add_argument("--aux-weight", type=float, default=1.0)
    ap.add_argument("--aux-batch", type=int, default=256)
    ap.add_argument("--pre-epochs", type=int, default=5)
    trunk_options(ap, weight=200.0, train_share=0.7)
    ap.add_argument("--train-samples", type=int, default=0, help="use only the first N samples")
    ap.add_argument("--cache", default="", help="a folder for the decoded distances")
    ap.add_argument("--chunks", default="", help="A:B: only compute unlabelled chunks A..B-1 into --cache, then exit")
    a = ap.parse_args()
    torch.set_num_threads(1)
    lcollision.set_threads(1)
    space = lcollision.PoseSpace(a.model)
    R, Ztr, ytr, bits, Zte, yte = load_typed(a.train, a.test, a.train_samples)

    tri, types, Y, mu, sd = typed_split(Ztr, bits, a.train_share, a.min_count)
    ntr = len(tri)
    K = len(types)
    Xtr, Xte = (Ztr - mu) / sd, (Zte - mu) / sd

    Xu = np.zeros((0, Ztr.shape[1]), np.float32)
    A = 0
    if a.mode != "none":
        vreg = geodesic_regions(np.asarray(space.reference), np.asarray(space.faces), R)
        keys = farthest_points(np.asarray(space.reference), a.keys)
        Zu, Fu, Ftr = distances_cached(a, space, Ztr, keys, vreg, R)
        if a.chunks:
            return
        # the pool: the unlabelled codes and the training split (its decodes are free too)
        Xu = np.concatenate([(Zu - mu) / sd, Xtr[tri]])
        Fp = np.concatenate([Fu, Ftr[tri]])
        Fp = np.log(np.minimum(Fp, 1.0) + 0.01)  # metres (ratios inside a region): mm matter near 0
        fm, fs = Fp.mean(0), Fp.std(0)
        keep = fs > 1e-4
        Fp = ((Fp[:, keep] - fm[keep]) / fs[keep]).astype(np.float32)
        A = Fp.shape[1]
        print(f"{len(Zu)} unlabelled + {ntr} training codes, {A} distance targets", flush=True)
        Fp_t = torch.tensor(Fp)
    Xtr_t, Xte_t = torch.tensor(Xtr, dtype=torch.float32), torch.tensor(Xte, dtype=torch.float32)
    Xu_t = torch.tensor(Xu, dtype=torch.float32)
    ytr_t, Y_t = torch.tensor(ytr), torch.tensor(Y)

    torch.manual_seed(0)
    trunk, width = silu_trunk(Xtr.shape[1], a.trunk)
    head = torch.nn.Linear(width, K + 1)
    aux = torch.nn.Linear(width, max(A, 1))
    gen = torch.Generator().manual_seed(1)

    def forward(X):
        tl = head(trunk(X))
        return noisy_or(tl), tl

    bce = torch.nn.BCEWithLogitsLoss()

    def aux_loss(rows):
        return torch.nn.functional.mse_loss(aux(trunk(Xu_t[rows])), Fp_t[rows])

    def labelled_loss(j):
        g, tl = forward(Xtr_t[j])
        loss = bce(g, ytr_t[j]) + a.weight * bce(tl, Y_t[j])
        if a.mode == "joint" or (a.mode == "pretrain" and a.aux_weight > 0):
            rows = torch.randint(len(Xu_t), (a.aux_batch,), generator=gen)
            loss = loss + a.aux_weight * aux_loss(rows)
        return loss

    t0 = time.time()

    def report(epoch):
        p, acc, fp, fn = test_rates(forward, Xte_t, yte)
        print(f"epoch {epoch}: test {100 * acc:.2f}% fp {100 * fp:.1f}% fn {100 * fn:.1f}% "
              f"({time.time() - t0:.0f} s)", flush=True)

    if a.mode == "pretrain":
        def pre_report(epoch):
            with torch.no_grad():
                r = torch.arange(min(20000, len(Xu_t)))
                print(f"pretrain epoch {epoch}: distance MSE {aux_loss(r).item():.4f} "
                      f"({time.time() - t0:.0f} s)", flush=True)
        fit(list(trunk.parameters()) + list(aux.parameters()), np.arange(len(Xu)), a.pre_epochs,
            aux_loss, pre_report, batch=a.aux_batch)
    params = list(trunk.parameters()) + list(head.parameters()) + list(aux.parameters())
    fit(params, tri, a.epochs, labelled_loss, report)


if __name__ == "__main__":
    main()
