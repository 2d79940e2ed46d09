#!/usr/bin/env python3
"""Experiment (session 19): does each exact label say something about a whole ray of codes?

Measured on SCAPE (--check 1500: 1,500 box codes, exact labels of the scaled codes): with c
the box centre (itself free), a code z free implies c + t (z - c) free for t = 0.5 / 0.8 / 0.95
in 99.8 / 98.0 / 99.3% of the free codes, and z colliding implies c + t (z - c), clamped into
the box, colliding for t = 1.05 / 1.1 / 1.3 in 99.8 / 99.7 / 99.6%: the free set is close to
star-shaped around c. So every labelled code gives, for no exact label,
pseudo-labels along its ray: inwards of a free code free (with every contact type absent),
outwards of a colliding code colliding (its types unknown). Each training step adds, beside the
batch of 64 labelled codes, one pseudo-labelled code per labelled one at a fresh random t
(free: t ~ U(--free-t, 1); colliding: t ~ U(1, --coll-t), the code then clamped into the box,
since nearly every box code of 50 dimensions lies close to the box's edge in one of them),
weighted --pseudo-weight. --pseudo-weight 0 is the labels alone (type_masks.py --arch trunk).

--check N first measures the prior itself on N box codes of seed 4321 (exact labels of the
scaled codes; these labels are only a measurement, nothing trains on them).

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/ray_labels.py \
      MODEL_DIR TRAIN.h5 TEST.h5 [--pseudo-weight 1] [--free-t 0.5] [--coll-t 1.3]

TRAIN.h5 must carry contact types (`augment --contacts R`). Needs Debian's python3-torch,
python3-numpy and python3-h5py. Seeds are fixed.
"""
import time

import numpy as np
import torch

import lcollision
from recipe import fit, load_typed, noisy_or, prototype_parser, rates, silu_trunk, trunk_options, typed_split


def check_prior(space, n, c, lo, hi):
    det = space.exact_detector()
    Z = np.asarray(space.sample_box(4321, 0, n), dtype=np.float64)

    def lab(codes):
        V = space.decode(codes.astype(np.float32))
        return np.asarray(det.collides(np.ascontiguousarray(V)), dtype=bool)

    y = lab(Z)
    for t in (0.5, 0.8, 0.95):
        yt = lab(c + t * (Z - c))
        print(f"prior: free at z -> free at t = {t}: {(~yt[~y]).mean():.4f} of {(~y).sum()}", flush=True)
    for t in (1.05, 1.1, 1.3):
        yt = lab(np.clip(c + t * (Z[y] - c), lo, hi))
        print(f"prior: colliding at z -> colliding at t = {t} (clamped into the box): {yt.mean():.4f} of {y.sum()}",
              flush=True)


def main():
    ap = prototype_parser(__doc__)
    ap.add_argument("--pseudo-weight", type=float, default=1.0)
    ap.add_argument("--free-t", type=float, default=0.5, help="free codes' rays: t ~ U(this, 1)")
    ap.add_argument("--coll-t", type=float, default=1.3, help="colliding codes' rays: t ~ U(1, this)")
    trunk_options(ap, weight=200.0, train_share=0.9)
    ap.add_argument("--check", type=int, default=0)
    a = ap.parse_args()
    torch.set_num_threads(1)
    lcollision.set_threads(1)
    space = lcollision.PoseSpace(a.model)
    box = np.asarray(space.box, dtype=np.float64)
    lo, hi = box[0], box[1]
    c = 0.5 * (lo + hi)
    if a.check > 0:
        check_prior(space, a.check, c, lo, hi)
    R, Ztr, ytr, bits, Zte, yte = load_typed(a.train, a.test)
    tri, types, Y, mu, sd = typed_split(Ztr, bits, a.train_share, a.min_count)
    K = len(types)
    norm = lambda Z: torch.tensor((Z - mu) / sd, dtype=torch.float32)
    Xtr, Xte = norm(Ztr), norm(Zte)
    # Rays in normalised units: x(t) = xc + t (x - xc), clamped into the box's image.
    xc, xlo, xhi = (norm(v[None])[0] for v in (c, lo, hi))
    ytr_t, Y_t = torch.tensor(ytr), torch.tensor(Y)
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(12345)
    trunk, width = silu_trunk(Xtr.shape[1], a.trunk)
    net = torch.nn.Sequential(trunk, torch.nn.Linear(width, K + 1))

    def forward(X):
        tl = net(X)
        return noisy_or(tl), tl

    bce = torch.nn.BCEWithLogitsLoss()
    bce_rows = torch.nn.BCEWithLogitsLoss(reduction="none")

    def batch_loss(j):
        g, tl = forward(Xtr[j])
        loss = bce(g, ytr_t[j]) + a.weight * bce(tl, Y_t[j])
        if a.pseudo_weight <= 0:
            return loss
        col = ytr_t[j] > 0.5
        u = torch.rand(len(j), generator=gen)
        t_free = a.free_t + (1 - a.free_t) * u
        t = torch.where(col, 1 + (a.coll_t - 1) * u, t_free)
        gp, tlp = forward(torch.clamp(xc + t[:, None] * (Xtr[j] - xc), xlo, xhi))
        lp = bce(gp, ytr_t[j])
        free = ~col
        if free.any():  # a free code has no contact type
            lp = lp + a.weight * bce_rows(tlp[free], torch.zeros_like(tlp[free])).mean() * free.float().mean()
        return loss + a.pseudo_weight * lp

    def report(epoch):
        net.eval()
        with torch.no_grad():
            p = torch.cat([torch.sigmoid(forward(Xte[i:i + 2000])[0]) for i in range(0, len(Xte), 2000)])
        net.train()
        acc, fp, fn = rates(p, torch.tensor(yte > 0.5))
        print(f"epoch {epoch}: test {100 * acc:.2f}% fp {100 * fp:.1f}% fn {100 * fn:.1f}% "
              f"({time.time() - t0:.0f} s)", flush=True)

    t0 = time.time()
    fit(list(net.parameters()), tri, a.epochs, batch_loss, report)


if __name__ == "__main__":
    main()
