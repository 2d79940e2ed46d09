#!/usr/bin/env python3
"""Experiment (session 21): a push fallback for the collision response, before its C++ port
(src/response/resolve.cpp, Resolver::push; docs/experiments.md, "The push fallback").

From the learned rounds' colliding point Z_R (lcollision.resolve with the exact fallback and
refinement off), D = the separating displacement of the colliding triangle pairs (each pushed
apart along its penetration axis by its depth, half per triangle, averaged per vertex), dz =
argmin ||J dz - D||^2 with J the Jacobian of decode at Z_R (forward differences), then the ray
Z_R + s dz, s = 1, 2, 4, ... (exact checks) until free and bisected; when the ray's energy
stops falling its best point starts the next ray (--iterations, default 6; 1: one ray). The
free point is refined towards Z* (10 bisection steps) and its drift compared with the
default resolve's on the same start (the anchor's fallback). Only starts whose rounds do not
certify are counted.

  PYTHONPATH=build/python /usr/bin/python3 scripts/experiments/push_fallback.py \
      MODEL_DIR DETECTOR N_POSES UNIT_MM OUT.json [--metric mesh] [--iterations 6] [--from-start]

--from-start pushes from Z* itself instead of Z_R (no learned rounds). Session 21, 40 poses
each: SCAPE (m_scape, pt2e5_e10.pt, unit 1000) certified 35 of 40, drift 40.2 mm against 45.3
mm for the anchor's fallback on those 35; the demo's body (--metric mesh, unit 100) 29 of 40,
79.7 mm against 102.8 mm. An earlier variant (one yes / no ray per iteration, no re-start)
certified 39 of 40 SCAPE poses at 41.8 against 44.3 mm, and from Z* (--from-start) 22 of 40
at 51.5 mm where the rounds and the anchor's fallback took 29.3 mm.
"""
import argparse, json, time
import numpy as np
import lcollision as L

ap = argparse.ArgumentParser()
ap.add_argument("model"); ap.add_argument("detector"); ap.add_argument("n", type=int)
ap.add_argument("unit_mm", type=float); ap.add_argument("out")
ap.add_argument("--metric", default="latent"); ap.add_argument("--iterations", type=int, default=6)
ap.add_argument("--from-start", action="store_true")
args = ap.parse_args()
space = L.PoseSpace(args.model); net = L.Detector(args.detector); det = space.exact_detector()
F = space.faces; lo, hi = [np.asarray(b, np.float64) for b in space.box]
width = hi - lo
unit = args.unit_mm
ITERS = args.iterations


def pd_axes(T1, T2):
    # T1, T2: [P,3,3]. Returns depth [P], direction d [P,3] to move T1 (T2 moves -d).
    e1 = np.stack([T1[:,1]-T1[:,0], T1[:,2]-T1[:,1], T1[:,0]-T1[:,2]], 1)
    e2 = np.stack([T2[:,1]-T2[:,0], T2[:,2]-T2[:,1], T2[:,0]-T2[:,2]], 1)
    n1 = np.cross(e1[:,0], e1[:,1]); n2 = np.cross(e2[:,0], e2[:,1])
    ax = [n1, n2] + [np.cross(e1[:,i], e2[:,j]) for i in range(3) for j in range(3)]
    A = np.stack(ax, 1)                               # [P,11,3]
    nrm = np.linalg.norm(A, axis=2, keepdims=True)
    ok = nrm[...,0] > 1e-12
    U = A / np.maximum(nrm, 1e-300)
    p1 = np.einsum('pak,pvk->pav', U, T1); p2 = np.einsum('pak,pvk->pav', U, T2)
    o1 = p1.max(2) - p2.min(2); o2 = p2.max(2) - p1.min(2)
    o = np.minimum(o1, o2); o[~ok] = np.inf
    a = o.argmin(1); idx = np.arange(len(a))
    depth = np.maximum(o[idx, a], 0)
    sgn = np.where(o1[idx, a] < o2[idx, a], -1.0, 1.0)
    return depth, sgn[:, None] * U[idx, a]

def push_field(V, res):
    P = res.pairs; fa, fb = F[P[:,0]], F[P[:,1]]
    d, u = pd_axes(V[fa], V[fb])
    D = np.zeros_like(V); cnt = np.zeros(len(V))
    for k in range(3):
        np.add.at(D, fa[:,k], 0.5 * d[:,None] * u); np.add.at(D, fb[:,k], -0.5 * d[:,None] * u)
        np.add.at(cnt, fa[:,k], 1); np.add.at(cnt, fb[:,k], 1)
    D[cnt > 0] /= cnt[cnt > 0][:, None]
    return D

def jac(z):
    h = 1e-3 * width
    Zs = np.repeat(z[None].astype(np.float32), len(z), 0) + np.diag(h).astype(np.float32)
    Vs = space.decode(Zs); V0 = space.decode(z.astype(np.float32))
    hd = (Zs - z[None].astype(np.float32)).diagonal().astype(np.float64)
    return ((Vs - V0[None]).reshape(len(z), -1) / hd[:, None]).T, V0   # [3V, L]

def bisect(zc, zf, steps):   # zc colliding, zf free; return free point nearest zc
    a, b = 0.0, 1.0
    for _ in range(steps):
        m = 0.5 * (a + b); zm = zc + m * (zf - zc)
        if det.collides(space.decode(zm.astype(np.float32))): a = m
        else: b = m
    return zc + b * (zf - zc)

def push(zr, zs):
    J, V = jac(zr)
    JtJ = J.T @ J; lam = 1e-6 * np.trace(JtJ) / len(zr)
    z = zr.astype(np.float64).copy(); checks = 0
    res = det.check(V); checks += 1
    for it in range(ITERS):
        if not res.colliding: return z, checks, it
        D = push_field(V, res)
        dz = np.linalg.solve(JtJ + lam * np.eye(len(z)), J.T @ D.ravel())
        s = 1.0; prev = 0.0; best = None; worse = 0
        for k in range(16):
            zt = np.clip(z + s * dz, lo, hi); Vt = space.decode(zt.astype(np.float32))
            rt = det.check(Vt); checks += 1
            if not rt.colliding:
                a, b = prev, s
                for kk in range(6):
                    m = 0.5 * (a + b); checks += 1
                    if det.collides(space.decode(np.clip(z + m * dz, lo, hi).astype(np.float32))): a = m
                    else: b = m
                return np.clip(z + b * dz, lo, hi), checks, it
            if best is None or rt.energy < best[0]: best = (rt.energy, zt, Vt, rt); worse = 0
            else:
                worse += 1
                if worse >= 2: break
            prev = s; s *= 2
        z, V, res = best[1], best[2], best[3]
    return None, checks, ITERS

out = []; t0 = time.time(); drawn = 0
zs_all = space.sample_box(1, 0, 20 * args.n)
for z in zs_all:
    if len(out) >= args.n: break
    drawn += 1
    V0 = space.decode(z)
    if not det.collides(V0): continue
    r0 = L.resolve(space, net, z, exact_fallback=False, exact_refine=False, metric=args.metric)
    if r0.certified: continue
    base = L.resolve(space, net, z, metric=args.metric, push_fallback=False)  # the anchor's fallback
    zr = np.asarray(r0.z, np.float64)
    t1 = time.time(); zp, checks, its = push(z.astype(np.float64) if args.from_start else zr, z); t_push = time.time() - t1
    rec = dict(base_drift=unit * np.linalg.norm(base.mesh_after - V0, axis=1).mean(),
               base_ms=base.ms, ok=zp is not None, its=its, push_ms=1000 * t_push)
    if zp is not None:
        zf = bisect(z.astype(np.float64), zp, 10)
        Vf = space.decode(zf.astype(np.float32)); assert not det.collides(Vf)
        rec['push_drift'] = unit * np.linalg.norm(Vf - V0, axis=1).mean()
        rec['push_raw_drift'] = unit * np.linalg.norm(space.decode(zp.astype(np.float32)) - V0, axis=1).mean()
    out.append(rec)
    if len(out) % 10 == 0:
        ok = [r for r in out if r['ok']]
        print(len(out), 'ok %d' % len(ok), 'base %.1f' % np.mean([r['base_drift'] for r in out]),
              'base(ok) %.1f push %.1f raw %.1f' % (np.mean([r['base_drift'] for r in ok]), np.mean([r['push_drift'] for r in ok]), np.mean([r['push_raw_drift'] for r in ok])) if ok else '',
              'its %.1f' % np.mean([r['its'] for r in ok]) if ok else '', flush=True)
json.dump(out, open(args.out, 'w'))
