#!/usr/bin/env python3
"""Experiment (session 15): does each contact type depend on few code dimensions, and does a
network that sees only those learn the types (and so the collision bit) from fewer labels?

A contact type (regions a, b of R geodesic regions, as `augment --contacts R`) depends on the
relative motion of its two regions. The script measures, by central differences of the
decoder on a few training codes, how much each latent dimension d moves region a against
region b (RMS of d(x_i - x_j)/dz_d over i in a, j in b; for a = b over pairs inside a), keeps
for each type the dimensions with at least --keep times its largest sensitivity, and trains
  --arch trunk   a shared SiLU MLP (--trunk widths, default 512,256,256) with one logit per type (the baseline: the
                 contact head of `train-detector --contact-weight`, as contact_types.py --loss or)
  --arch masked  one small MLP per type (--hidden H1,H2) on the type's dimensions only
  --arch both    the two logits added
--inputs zdist feeds every arch the codes and, from the decoded mesh, per type the smallest
distance between --keys farthest-point-sampled vertices of its two regions (for a = b: the
smallest current / reference distance ratio of the pairs inside the region), normalised: is a
coarse geometric summary worth its decode (SCAPE 0.33 ms) per query?
The collision probability is the noisy OR of the type probabilities (types seen fewer than
--min-count times in the training split share one "other" output of the trunk, or of an
unmasked small MLP for --arch masked). Loss: BCE on the collision bit + W x mean BCE of the
types. Same recipe as the other prototypes (AdamW 1e-3, decay 0.1, cosine to 1%, batch 64, a
seeded 70% of the training file, --train-share). Prints test accuracy / fp / fn every 5 epochs.
--fourier N appends random Fourier features of the normalised codes (session 31; B seeded,
std --fourier-scale). Regularisers of the trunk (session 16): --dropout P after each hidden layer, --input-noise S
(Gaussian noise of std S added to the normalised codes of each batch), --ema D (the test
reports use an exponential moving average of the weights with decay D per step).

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/type_masks.py \
      MODEL_DIR TRAIN.h5 TEST.h5 [--arch masked] [--keep 0.2] [--weight 0.65]

TRAIN.h5 must carry contact types (`augment --contacts R`). Needs Debian's python3-torch,
python3-numpy and python3-h5py. Seeds are fixed.
"""
import time

import numpy as np
import torch

import lcollision
from contact_types import geodesic_regions
from key_vertex_inputs import farthest_points
from recipe import fit, load_typed, prototype_parser, rates, trunk_options, type_targets


def sensitivities(space, Z, sd, vreg, R, eps=0.05):
    """Per latent dimension d: (d, per code and region mean of dx/dz_d [B, R, 3], mean of
    |dx/dz_d|^2 [B, R]), by central differences of the decoder (normalised units)."""
    nv = len(vreg)
    onehot = np.zeros((nv, R))
    onehot[np.arange(nv), vreg] = 1
    cnt = onehot.sum(0)
    for d in range(Z.shape[1]):
        Zp, Zm = Z.copy(), Z.copy()
        Zp[:, d] += eps * sd[d]
        Zm[:, d] -= eps * sd[d]
        dx = (space.decode(Zp).astype(np.float64) - space.decode(Zm).astype(np.float64)) / (2 * eps)
        mean = np.einsum("bvc,vr->brc", dx, onehot) / cnt[None, :, None]
        sq = np.einsum("bv,vr->br", (dx ** 2).sum(2), onehot) / cnt[None, :]
        yield d, mean, sq


def type_sensitivity(space, Z, sd, vreg, R):
    """S [T, D] (types in type_index order): RMS over the codes of E||dx_i - dx_j||^2 over
    i in a, j in b = sq_a + sq_b - 2 mean_a . mean_b."""
    D = Z.shape[1]
    a_idx, b_idx = np.triu_indices(R)
    S = np.zeros((len(a_idx), D))
    for d, mean, sq in sensitivities(space, Z, sd, vreg, R):
        dot = np.einsum("brc,bsc->brs", mean, mean)
        e = sq[:, a_idx] + sq[:, b_idx] - 2 * dot[:, a_idx, b_idx]
        S[:, d] = np.sqrt(np.maximum(e, 0).mean(0))
    return S


def region_distances(space, Z, keys, vreg, R):
    """[B, T] per type: min key-point distance between its regions (a != b) or min
    current/reference distance ratio inside the region (a = b); types without a key pair: 10."""
    kreg = vreg[keys]
    ref = np.asarray(space.reference)[keys]
    dref = np.linalg.norm(ref[:, None] - ref[None], axis=2)
    ia, ib = np.triu_indices(R)
    pair_type = np.full((R, R), -1)
    pair_type[ia, ib] = np.arange(len(ia))
    pair_type[ib, ia] = np.arange(len(ia))
    i, j = np.triu_indices(len(keys), 1)  # key pairs i < j
    ti = pair_type[kreg[i], kreg[j]]
    order = np.argsort(ti, kind="stable")
    i, j, ti = i[order], j[order], ti[order]
    present, starts = np.unique(ti, return_index=True)
    same = kreg[i] == kreg[j]
    scale = np.where(same, 1 / np.maximum(dref[i, j], 1e-9), 1.0).astype(np.float32)
    out = np.full((len(Z), len(ia)), 10.0, np.float32)
    for b in range(0, len(Z), 500):
        V = space.decode(Z[b:b + 500])[:, keys, :].astype(np.float32)
        val = np.linalg.norm(V[:, i] - V[:, j], axis=2) * scale
        out[b:b + 500, present] = np.minimum.reduceat(val, starts, axis=1)
    return out


class Grouped(torch.nn.Module):
    """K small MLPs, each on the masked input: X [B, D] -> logits [B, K]."""

    def __init__(self, mask, h1, h2):
        super().__init__()
        K, D = mask.shape
        self.register_buffer("mask", torch.tensor(mask, dtype=torch.float32)[:, :, None])
        fan = mask.sum(1).clip(min=1)
        self.w1 = torch.nn.Parameter(torch.randn(K, D, h1) / torch.tensor(np.sqrt(fan), dtype=torch.float32)[:, None, None])
        self.b1 = torch.nn.Parameter(torch.zeros(K, h1))
        self.w2 = torch.nn.Parameter(torch.randn(K, h1, h2) / np.sqrt(h1))
        self.b2 = torch.nn.Parameter(torch.zeros(K, h2))
        self.w3 = torch.nn.Parameter(torch.randn(K, h2) / np.sqrt(h2))
        self.b3 = torch.nn.Parameter(torch.zeros(K))

    def forward(self, X):
        h = torch.nn.functional.silu(torch.einsum("bd,kdh->bkh", X, self.w1 * self.mask) + self.b1)
        h = torch.nn.functional.silu(torch.einsum("bkh,khg->bkg", h, self.w2) + self.b2)
        return torch.einsum("bkg,kg->bk", h, self.w3) + self.b3


def main():
    ap = prototype_parser(__doc__)
    ap.add_argument("--arch", choices=["trunk", "masked", "both"], default="masked")
    ap.add_argument("--keep", type=float, default=0.2)
    ap.add_argument("--hidden", default="32,16")
    trunk_options(ap, weight=0.65, train_share=0.7)
    ap.add_argument("--sens-codes", type=int, default=200)
    ap.add_argument("--inputs", choices=["z", "zdist"], default="z")
    ap.add_argument("--keys", type=int, default=256)
    ap.add_argument("--train-samples", type=int, default=0, help="use only the first N samples")
    ap.add_argument("--dropout", type=float, default=0.0)
    ap.add_argument("--input-noise", type=float, default=0.0)
    ap.add_argument("--ema", type=float, default=0.0)
    ap.add_argument("--fourier", type=int, default=0,
                    help="append N random Fourier features sin/cos(X B) of the normalised codes (session 31)")
    ap.add_argument("--fourier-scale", type=float, default=1.0, help="std of B's entries")
    a = ap.parse_args()
    torch.set_num_threads(1)
    lcollision.set_threads(1)
    space = lcollision.PoseSpace(a.model)
    R, Ztr, ytr, bits, Zte, yte = load_typed(a.train, a.test, a.train_samples)
    assert np.all((bits.sum(1) > 0) == (ytr > 0.5)), "contact bits disagree with colliding"

    ntr = int(a.train_share * len(Ztr))
    tri = np.random.default_rng(0).permutation(len(Ztr))[:ntr]
    types, Y = type_targets(bits, tri, a.min_count)
    K = len(types)
    mu, sd = Ztr[tri].mean(0), Ztr[tri].std(0) + 1e-8
    t0 = time.time()
    vreg = geodesic_regions(np.asarray(space.reference), np.asarray(space.faces), R)
    S = type_sensitivity(space, Ztr[tri[:a.sens_codes]], sd, vreg, R)[types]
    mask = S >= a.keep * S.max(1, keepdims=True)
    nd = mask.sum(1)
    print(f"{K} types (>= {a.min_count} of {ntr}), other share {Y[tri, K].mean():.4f}; "
          f"sensitivities in {time.time() - t0:.0f} s; dims per type at keep {a.keep}: "
          f"mean {nd.mean():.1f} median {np.median(nd):.0f} min {nd.min()} max {nd.max()} of {Ztr.shape[1]}",
          flush=True)

    Xtr, Xte = (Ztr - mu) / sd, (Zte - mu) / sd
    if a.fourier > 0:
        B = np.random.default_rng(1).normal(0, a.fourier_scale, (Xtr.shape[1], a.fourier))
        Xtr, Xte = ([X, np.sin(X @ B), np.cos(X @ B)] for X in (Xtr, Xte))
        Xtr, Xte = np.concatenate(Xtr, 1), np.concatenate(Xte, 1)
        mask = np.concatenate([mask, np.ones((K, 2 * a.fourier), bool)], 1)
    if a.inputs == "zdist":
        t0 = time.time()
        keys = farthest_points(np.asarray(space.reference), a.keys)
        Ftr, Fte = (region_distances(space, Z, keys, vreg, R) for Z in (Ztr, Zte))
        fm, fs = Ftr[tri].mean(0), Ftr[tri].std(0) + 1e-6
        Xtr = np.concatenate([Xtr, (Ftr - fm) / fs], 1)
        Xte = np.concatenate([Xte, (Fte - fm) / fs], 1)
        mask = np.concatenate([mask, np.ones((K, Ftr.shape[1]), bool)], 1)
        print(f"region distances of {a.keys} keys in {time.time() - t0:.0f} s", flush=True)
    Xtr, Xte = torch.tensor(Xtr, dtype=torch.float32), torch.tensor(Xte, dtype=torch.float32)
    ytr_t, Y_t = torch.tensor(ytr), torch.tensor(Y)
    torch.manual_seed(0)
    D = Xtr.shape[1]
    h1, h2 = (int(x) for x in a.hidden.split(","))
    mods = torch.nn.ModuleDict()
    if a.arch in ("trunk", "both"):
        layers, width = [], D
        for w in (int(x) for x in a.trunk.split(",")):
            layers += [torch.nn.Linear(width, w), torch.nn.SiLU()]
            if a.dropout > 0:
                layers.append(torch.nn.Dropout(a.dropout))
            width = w
        mods["trunk"] = torch.nn.Sequential(*layers, torch.nn.Linear(width, K + 1))
    if a.arch in ("masked", "both"):
        full = np.ones((1, D), bool)
        mods["grouped"] = Grouped(np.concatenate([mask, full]), h1, h2)
    nparam = sum(p.numel() for p in mods.parameters())
    print(f"arch {a.arch}: {nparam} parameters", flush=True)

    def forward(X):
        tl = sum(m(X) for m in mods.values())
        log_free = torch.nn.functional.logsigmoid(-tl).sum(1).clamp(max=-1e-6)
        return torch.log(-torch.expm1(log_free)) - log_free, tl

    bce = torch.nn.BCEWithLogitsLoss()

    def batch_loss(j):
        X = Xtr[j]
        if a.input_noise > 0:
            X = X + a.input_noise * torch.randn_like(X)
        g, tl = forward(X)
        return bce(g, ytr_t[j]) + a.weight * bce(tl, Y_t[j])

    params = list(mods.parameters())
    ema = [q.detach().clone() for q in params] if a.ema > 0 else []

    def average():
        with torch.no_grad():
            for q, e in zip(params, ema):
                e.mul_(a.ema).add_(q, alpha=1 - a.ema)

    def report(epoch):
        mods.eval()
        with torch.no_grad():
            live = [q.clone() for q in params] if a.ema > 0 else []
            for q, e in zip(params if live else [], ema):
                q.copy_(e)
            p = torch.cat([torch.sigmoid(forward(Xte[i:i + 2000])[0]) for i in range(0, len(Xte), 2000)])
            for q, l in zip(params, live):
                q.copy_(l)
        mods.train()
        acc, fp, fn = rates(p, torch.tensor(yte > 0.5))
        print(f"epoch {epoch}: test {100 * acc:.2f}% fp {100 * fp:.1f}% fn {100 * fn:.1f}% "
              f"({time.time() - t0:.0f} s)", flush=True)

    t0 = time.time()
    fit(params, tri, a.epochs, batch_loss, report, after_step=average if a.ema > 0 else None)


if __name__ == "__main__":
    main()
