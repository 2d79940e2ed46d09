#!/usr/bin/env python3
"""Fit a pose with the learned collision constraint in a PyTorch optimisation loop, then check
the result with the exact detector.

Starting from a penetrating code z* (a box sample the classifier calls colliding and the exact
detector confirms, as `lcollision resolve --random` picks them), it minimises

    ||z - z*||^2 + w * relu(logit(z) - logit(t))     logit = lcollision.collision_logit(z, net)
    (--penalty probability: ||z - z*||^2 + w * relu(p(z) - t), p = lcollision.collision_probability)

with Adam (the gradients come from the C++ detector through torch.autograd), decodes z and runs
the exact SelfCollisionDetector on the mesh; while the mesh still collides it halves t and goes
on from there (as the certified response does). For comparison it also runs lcollision.resolve
on the same start. The logit is the default because deep inside the colliding region the
float32 probability is exactly 1 and its gradient 0 (a probability penalty then cannot move).

Run (Debian's python3, the module from the build tree):

    PYTHONPATH=build/python /usr/bin/python3 examples/fit_pose.py --model MODEL_DIR --detector DETECTOR.pt

MODEL_DIR from `lcollision train-embedding`, DETECTOR.pt from `lcollision train-detector`
(`--activation softplus` gives the smoothest loss). A tiny model to try it on in seconds:

    build/python/lcol_py_test_model /tmp/lcol_tube     # built with the tests
    PYTHONPATH=build/python /usr/bin/python3 examples/fit_pose.py --model /tmp/lcol_tube --detector /tmp/lcol_tube/detector.pt
"""
import argparse
import sys

import numpy as np
import torch

import lcollision


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, help="model folder (train-embedding)")
    ap.add_argument("--detector", required=True, help="detector file (train-detector)")
    ap.add_argument("--seed", type=int, default=12, help="box sampler seed of the start")
    ap.add_argument("--threshold", type=float, default=0.4, help="penalise p(z) above this")
    ap.add_argument("--weight", type=float, default=10.0, help="penalty weight w")
    ap.add_argument("--steps", type=int, default=200, help="Adam steps per round")
    ap.add_argument("--lr", type=float, default=0.05)
    ap.add_argument("--penalty", choices=["probability", "logit"], default="logit",
                    help="probability: relu(p(z) - t) (stalls where p saturates at 1)")
    ap.add_argument("--rounds", type=int, default=4, help="threshold halvings while the mesh collides")
    a = ap.parse_args()

    space = lcollision.PoseSpace(a.model)
    net = lcollision.Detector(a.detector, latent_dim=space.latent_dim)
    exact = space.exact_detector()

    # A penetrating start: the first box code the classifier and the exact detector call colliding.
    z_star = None
    for i in range(2000):
        z = space.sample_box(a.seed, i, 1)[0]
        if net.probability(z) > 0.5 and exact.collides(space.decode(z)):
            z_star, start_id = z, i
            break
    if z_star is None:
        sys.exit("fit_pose: no colliding start among 2000 box samples")
    before = exact.check(space.decode(z_star))

    print(f"start {start_id} (seed {a.seed}): p = {net.probability(z_star):.3f}, exact: "
          f"{before.num_pairs} pairs, energy {before.energy:.4g}")
    zs = torch.from_numpy(z_star)
    z = zs.clone().requires_grad_(True)
    t = a.threshold
    for rnd in range(a.rounds):
        opt = torch.optim.Adam([z], lr=a.lr)
        t_logit = float(np.log(t / (1 - t)))
        for step in range(a.steps):
            opt.zero_grad()
            if a.penalty == "probability":
                c = torch.relu(lcollision.collision_probability(z, net) - t)
            else:
                c = torch.relu(lcollision.collision_logit(z, net) - t_logit)
            loss = ((z - zs) ** 2).sum() + a.weight * c
            loss.backward()
            opt.step()
        z_fit = z.detach().numpy().copy()
        after = exact.check(space.decode(z_fit))
        print(f"round {rnd + 1} (t = {t:.3g}): loss {loss.item():.4f}, p = {net.probability(z_fit):.3f}, "
              f"|z - z*| = {np.linalg.norm(z_fit - z_star):.3f}, exact: {after.num_pairs} pairs, "
              f"energy {after.energy:.4g}")
        if not after.colliding:
            break
        t /= 2
    print(f"PyTorch fit: {'collision-free (exact detector)' if not after.colliding else 'still colliding'}")
    r = lcollision.resolve(space, net, z_star)
    print(f"lcollision.resolve: certified {r.certified}, |z - z*| = {r.distance:.3f}, "
          f"{r.iterations} iterations, {r.ms:.1f} ms, pairs {r.pairs_before} -> {r.pairs_after}")


if __name__ == "__main__":
    main()
