"""The training recipe the Python prototypes share (sessions 11-15): AdamW lr 1e-3, weight
decay 0.1, cosine decay to 1% over all steps, batch 64, one seeded shuffle per epoch of the
training rows, a test report every 5 epochs and after the last; and the loading of a training
file with contact types and a test file that type_masks.py and unlabelled_geometry.py share."""
import argparse
import os
import time

import h5py
import numpy as np
import torch


def prototype_parser(doc):
    """The prototypes' command line: MODEL_DIR TRAIN.h5 TEST.h5, described by doc's first paragraph."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("train")
    ap.add_argument("test")
    return ap


def trunk_options(ap, weight, train_share):
    """The trunk prototypes' shared options: --trunk widths, --weight W of the contact types'
    mean BCE, --min-count, --epochs and --train-share (the seeded share of the file trained on)."""
    ap.add_argument("--trunk", default="512,256,256", help="the shared trunk's widths")
    ap.add_argument("--weight", type=float, default=weight, help="W of the contact types' mean BCE")
    ap.add_argument("--min-count", type=int, default=30)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--train-share", type=float, default=train_share, help="share of the file trained on")


def load_typed(train, test, first=0):
    """(R, Ztr, ytr, bits [M, T] 0/1, Zte, yte) of a training file with contact types
    (`augment --contacts R`; only its first `first` samples when > 0) and a test file."""
    h = h5py.File(train, "r")
    R = int(h.attrs["contact_regions"])
    Ztr, ytr = h["zall"][:], h["colliding"][:].astype(np.float32)
    T = R * (R + 1) // 2
    bits = np.unpackbits(h["contacts"][:], axis=1, bitorder="little")[:, :T]
    if first > 0:
        Ztr, ytr, bits = Ztr[:first], ytr[:first], bits[:first]
    h = h5py.File(test, "r")
    return R, Ztr, ytr, bits, h["zall"][:], h["colliding"][:].astype(np.float32)


def type_targets(bits, train_rows, min_count):
    """(types seen >= min_count times in the training rows, Y [M, K + 1] float32: their bits and
    one "other" bit for the rest)."""
    types = np.flatnonzero(bits[train_rows].sum(0) >= min_count)
    Y = np.concatenate([bits[:, types], (np.delete(bits, types, axis=1).sum(1) > 0)[:, None]], 1)
    return types, Y.astype(np.float32)


def fit(params, train_rows, epochs, batch_loss, report, batch=64, after_step=None):
    """Trains `params` on `train_rows` (indices): batch_loss(rows tensor) -> scalar loss;
    report(epoch, 1-based) after every 5th and the last epoch; after_step() after every
    optimiser step (e.g. a weight average)."""
    ntr = len(train_rows)
    steps = epochs * (ntr // batch)
    opt = torch.optim.AdamW(params, 1e-3, weight_decay=0.1)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.01 + 0.99 * 0.5 * (1 + np.cos(np.pi * min(s, steps) / steps)))
    rows = torch.as_tensor(train_rows)
    for e in range(epochs):
        order = torch.randperm(ntr)
        for b in range(0, ntr - batch + 1, batch):
            opt.zero_grad()
            batch_loss(rows[order[b:b + batch]]).backward()
            opt.step()
            sched.step()
            if after_step is not None:
                after_step()
        if e % 5 == 4 or e == epochs - 1:
            report(e + 1)


def rates(p, colliding):
    """(accuracy, fp rate, fn rate) of probabilities p >= 0.5 against bool labels (tensors)."""
    pred = p >= 0.5
    acc = (pred == colliding).float().mean().item()
    fn = (~pred & colliding).sum().item() / max(1, colliding.sum().item())
    fp = (pred & ~colliding).sum().item() / max(1, (~colliding).sum().item())
    return acc, fp, fn


def typed_split(Ztr, bits, train_share, min_count):
    """(tri, types, Y, mu, sd): the seeded share of the training rows trained on (a permutation
    of seed 0), the contact types kept with their targets (type_targets), and the mean and
    standard deviation of the codes trained on (the normalisation x = (z - mu) / sd)."""
    ntr = int(train_share * len(Ztr))
    tri = np.random.default_rng(0).permutation(len(Ztr))[:ntr]
    types, Y = type_targets(bits, tri, min_count)
    mu, sd = Ztr[tri].mean(0), Ztr[tri].std(0) + 1e-8
    return tri, types, Y, mu, sd


def silu_trunk(width, spec):
    """(the SiLU MLP of --trunk widths "512,256,256" on inputs of `width`, its output width);
    its layers are created in order, so a seeded torch gives the same weights in every script."""
    layers = []
    for w in (int(x) for x in spec.split(",")):
        layers += [torch.nn.Linear(width, w), torch.nn.SiLU()]
        width = w
    return torch.nn.Sequential(*layers), width


def noisy_or(tl):
    """The collision logit of the noisy OR of the type logits tl [B, K + 1]: log(P / (1 - P)),
    P = 1 - prod(1 - sigmoid(tl))."""
    log_free = torch.nn.functional.logsigmoid(-tl).sum(1).clamp(max=-1e-6)
    return torch.log(-torch.expm1(log_free)) - log_free


def test_rates(forward, Xte, yte):
    """(probabilities [N], accuracy, fp rate, fn rate) of forward(X) -> (collision logit, ...)
    on the test codes Xte (a tensor), in batches of 2000, against labels yte (0/1 numpy)."""
    with torch.no_grad():
        p = torch.cat([torch.sigmoid(forward(Xte[i:i + 2000])[0]) for i in range(0, len(Xte), 2000)])
    return (p,) + rates(p, torch.tensor(yte > 0.5))


def ranking(p, y):
    """(AUC, accuracy at fn 2%) of probabilities p against 0/1 labels y (numpy): threshold-free
    ranking quality, and the accuracy at the threshold that misses 2% of the colliding codes
    (chosen on these codes themselves: optimistic, the same for every detector)."""
    yb = y > 0.5
    order = np.argsort(p)
    ranks = np.empty(len(p))
    ranks[order] = np.arange(1, len(p) + 1)
    npos, nneg = yb.sum(), (~yb).sum()
    auc = (ranks[yb].sum() - npos * (npos + 1) / 2) / (npos * nneg)
    thr = np.sort(p[yb])[int(0.02 * npos)]
    return auc, ((p >= thr) == yb).mean()


def cached_array(cache, name, fn):
    """fn()'s array, kept as CACHE/NAME (.npy, written atomically) when cache is a folder:
    a later call with the same name loads it instead of computing it again."""
    path = os.path.join(cache, name) if cache else ""
    if path and os.path.exists(path):
        return np.load(path)
    t0 = time.time()
    F = fn()
    print(f"{name}: {len(F)} codes in {time.time() - t0:.0f} s", flush=True)
    if path:
        os.makedirs(cache, exist_ok=True)
        with open(path + ".tmp", "wb") as f:
            np.save(f, F)
        os.replace(path + ".tmp", path)
    return F
