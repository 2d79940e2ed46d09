#!/usr/bin/env python3
"""Experiment (session 11, README "Depth-norm targets and the other knobs"): is the input the
limit of the learned detector at 5e4 labels? Trains one plain MLP (512-256-256 SiLU, BCE on
`colliding` only; AdamW 1e-3, decay 0.1, cosine to 1%; batch 64, 30 epochs, a seeded 70% of
the training file) on either the latent codes, the exact decoded positions of NK
farthest-point-sampled vertices, or both, and prints test accuracy / fp / fn every 5 epochs.

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/key_vertex_inputs.py \
      MODEL_DIR TRAIN.h5 TEST.h5 [--keys 128] [--input z|pos|posz] [--cache FILE.npz]

Needs Debian's python3-torch, python3-numpy and python3-h5py (h5py is not a project
dependency; install it for this script). Seeds are fixed (sampling, split, weights, order).
"""
import argparse
import sys
import time

import h5py
import numpy as np
import torch

import lcollision
from recipe import fit, rates


def farthest_points(ref, n):
    idx = [0]
    d = np.linalg.norm(ref - ref[0], axis=1)
    for _ in range(n - 1):
        i = int(np.argmax(d))
        idx.append(i)
        d = np.minimum(d, np.linalg.norm(ref - ref[i], axis=1))
    return np.array(idx)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("train")
    ap.add_argument("test")
    ap.add_argument("--keys", type=int, default=128)
    ap.add_argument("--input", choices=["z", "pos", "posz"], default="pos")
    ap.add_argument("--cache", default="")
    ap.add_argument("--epochs", type=int, default=30)
    a = ap.parse_args()
    torch.set_num_threads(1)
    space = lcollision.PoseSpace(a.model)

    def load(f):
        h = h5py.File(f, "r")
        return h["zall"][:], h["colliding"][:].astype(np.float32)

    Ztr, ytr = load(a.train)
    Zte, yte = load(a.test)
    idx = farthest_points(space.reference, a.keys)

    def keypos(Z):
        out = np.empty((len(Z), a.keys * 3), np.float32)
        for b in range(0, len(Z), 1000):
            V = space.decode(Z[b:b + 1000])
            out[b:b + 1000] = V[:, idx, :].reshape(len(V), -1)
        return out

    t = time.time()
    if a.input == "z":
        Ptr = Pte = None
    else:
        try:
            c = np.load(a.cache)
            Ptr, Pte = c["tr"], c["te"]
        except (FileNotFoundError, ValueError):
            Ptr, Pte = keypos(Ztr), keypos(Zte)
            if a.cache:
                np.savez(a.cache, tr=Ptr, te=Pte)
        print(f"decoded in {time.time() - t:.0f} s", flush=True)
    feats = {"z": lambda Z, P: Z, "pos": lambda Z, P: P, "posz": lambda Z, P: np.concatenate([Z, P], 1)}
    Xtr, Xte = feats[a.input](Ztr, Ptr), feats[a.input](Zte, Pte)
    ntr = int(0.7 * len(Xtr))
    tri = np.random.default_rng(0).permutation(len(Xtr))[:ntr]
    mu, sd = Xtr[tri].mean(0), Xtr[tri].std(0) + 1e-8
    Xtr, Xte = torch.tensor((Xtr - mu) / sd), torch.tensor((Xte - mu) / sd)
    ytr, yte = torch.tensor(ytr), torch.tensor(yte)
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(Xtr.shape[1], 512), torch.nn.SiLU(),
                              torch.nn.Linear(512, 256), torch.nn.SiLU(),
                              torch.nn.Linear(256, 256), torch.nn.SiLU(), torch.nn.Linear(256, 1))
    lossf = torch.nn.BCEWithLogitsLoss()

    def report(epoch):
        with torch.no_grad():
            p = torch.sigmoid(net(Xte).squeeze(1))
        acc, fp, fn = rates(p, yte > 0.5)
        print(f"{a.input} keys={a.keys} epoch {epoch}: test classify {acc:.4f} fp {fp:.3f} "
              f"fn {fn:.3f} ({time.time() - t:.0f} s)", flush=True)

    fit(net.parameters(), tri, a.epochs, lambda j: lossf(net(Xtr[j]).squeeze(1), ytr[j]), report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
