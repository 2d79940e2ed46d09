"""The learned side through the binding: decode/encode, the detector's values and gradients
(against finite differences, and through torch autograd), a PyTorch optimisation loop, the
certified response (against the CLI), and argument errors. Model: lcol_py_test_model (a tiny
tube pose space and a softplus detector)."""

import json
import os
import shutil
import subprocess

import numpy as np
import pytest
import torch

import lcollision


def test_pose_space_decode_encode(space, model):
    L = space.latent_dim
    assert L == space.z0 * 3  # z0 = 3, z2 = 2: L = z0 (1 + z2)
    lo, hi = space.box
    assert lo.shape == hi.shape == (L,) and (lo < hi).all()
    Z = space.sample_box(5, 0, 4)
    assert Z.dtype == np.float32 and Z.shape == (4, L)
    assert ((Z >= lo) & (Z <= hi)).all()
    np.testing.assert_array_equal(space.sample_box(5, 2, 1)[0], Z[2])  # code i depends on (seed, i)
    M = space.decode(Z)
    assert M.dtype == np.float64 and M.shape == (4, space.num_vertices, 3)
    for i in range(4):
        np.testing.assert_array_equal(space.decode(Z[i]), M[i])
    np.testing.assert_array_equal(space.decode(Z[1].astype(np.float64)), M[1])
    # Encoding: batch == one by one (up to the batched float32 sums), deterministic.
    E = space.encode(M)
    assert E.dtype == np.float32 and E.shape == (4, L) and np.isfinite(E).all()
    np.testing.assert_allclose(space.encode(M[2]), E[2], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(space.encode(M), E)
    # The decoded meshes keep the reference's centroid (pose_space.h) and differ from each other.
    c = space.reference.mean(axis=0)
    np.testing.assert_allclose(M.mean(axis=1), np.broadcast_to(c, (4, 3)), atol=1e-9 * (1 + np.abs(M).max()))
    assert np.abs(M[0] - M[1]).max() > 1e-3
    # The exact detector of the topology agrees with a fresh one.
    det = space.exact_detector()
    fresh = lcollision.SelfCollisionDetector(space.faces, space.reference)
    for i in range(4):
        assert det.check(M[i]).energy == fresh.check(M[i]).energy


def test_exact_batch_on_decoded_poses(space):
    """Batch == loop on decoded tube poses (no real data needed; many self-collide)."""
    det = space.exact_detector()
    M = space.decode(space.sample_box(11, 0, 60))
    batch = det.check(M)
    flags = det.collides(M)
    n = 0
    for i, b in enumerate(batch):
        one = det.check(M[i])
        np.testing.assert_array_equal(b.pairs, one.pairs)
        np.testing.assert_array_equal(b.depths, one.depths)
        np.testing.assert_array_equal(b.vertex_energy, one.vertex_energy)
        assert b.energy == one.energy and flags[i] == one.colliding
        assert b.vertex_energy.sum() == pytest.approx(b.energy, rel=1e-9, abs=1e-300)
        n += b.colliding
    assert 0 < n < len(batch)


def test_detector_values(net, space, model):
    assert net.latent_dim == space.latent_dim and net.z0 == space.z0
    assert net.activation == "softplus"
    Z = np.ascontiguousarray(np.vstack([model[2], space.sample_box(3, 0, 6)]))
    p = net.probability(Z)
    assert p.dtype == np.float32 and p.shape == (Z.shape[0],)
    assert ((p >= 0) & (p <= 1)).all()
    assert (p[: len(model[2])] > 0.5).all()  # the starts are called colliding
    pv, gv = net.probability_and_gradient(Z)
    lv, lg = net.logit_and_gradient(Z)
    assert pv.shape == lv.shape == (Z.shape[0],) and gv.shape == lg.shape == Z.shape
    for i in range(Z.shape[0]):
        assert net.probability(Z[i]) == pytest.approx(p[i], rel=1e-6)
        pi, gi = net.probability_and_gradient(Z[i])
        li, lgi = net.logit_and_gradient(Z[i])
        assert isinstance(pi, float) and gi.shape == (space.latent_dim,)
        assert pi == pytest.approx(pv[i], rel=1e-6) and li == pytest.approx(lv[i], rel=1e-6)
        np.testing.assert_allclose(gi, gv[i], rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(lgi, lg[i], rtol=1e-5, atol=1e-7)
        # p = sigmoid(logit): chain rule between the two C++ gradients.
        assert pi == pytest.approx(1 / (1 + np.exp(-li)), rel=1e-5, abs=1e-7)
        np.testing.assert_allclose(gi, pi * (1 - pi) * lgi, rtol=2e-3, atol=1e-6)


def test_cascade_answers(net, space, model):
    """The cascade: the network outside [lo, hi), exact detection of the decoded mesh inside
    (against the exact detector's check); [0, inf) is exact detection; bad bands refused."""
    Z = np.ascontiguousarray(np.vstack([model[2], space.sample_box(8, 0, 80)]))
    p = net.probability(Z)
    det = space.exact_detector()
    truth = np.array([det.check(m).colliding for m in space.decode(Z)])
    lo, hi = float(np.quantile(p, 0.3)), float(np.quantile(p, 0.7))
    c = lcollision.Cascade(space, net, lo, hi)
    assert (c.lo, c.hi) == (lo, hi)
    r = c.detect(Z)
    assert r["colliding"].dtype == bool and r["colliding"].shape == (Z.shape[0],)
    np.testing.assert_array_equal(r["probability"], p)
    inside = (p >= lo) & (p < hi)
    assert 0 < inside.sum() < Z.shape[0]
    np.testing.assert_array_equal(r["deferred"], inside)
    assert r["deferred_count"] == inside.sum()
    np.testing.assert_array_equal(r["colliding"][inside], truth[inside])
    np.testing.assert_array_equal(r["colliding"][~inside], p[~inside] >= hi)
    exact = lcollision.Cascade(space, net, 0.0, float("inf"), threads=2).detect(Z)
    np.testing.assert_array_equal(exact["colliding"], truth)
    assert lcollision.Cascade(space, net, 0.5, 0.5).detect(Z[0])["deferred_count"] == 0
    with pytest.raises(ValueError, match="lo <= hi"):
        lcollision.Cascade(space, net, 0.7, 0.3)
    with pytest.raises(ValueError, match="z: has"):
        c.detect(np.zeros(space.latent_dim + 1, dtype=np.float32))


def _fd_directional(f, z, d, h):
    return (f(z + h * d) - f(z - h * d)) / (2 * h)


def test_gradients_match_finite_differences(net, space, model):
    """d logit / d z and d p / d z against central differences of the values, along random
    directions, at the colliding starts and random box codes (softplus: smooth)."""
    rng = np.random.default_rng(0)
    lo, hi = space.box
    Z = np.vstack([model[2][:4], space.sample_box(9, 0, 4)])
    logit = lambda z: net.logit_and_gradient(z.astype(np.float32))[0]
    prob = lambda z: net.probability_and_gradient(z.astype(np.float32))[0]
    h = 1e-2 * float(np.abs(hi - lo).mean())
    checked = 0
    for z in Z:
        _, g = net.logit_and_gradient(z)
        p, gp = net.probability_and_gradient(z)
        for _ in range(3):
            d = rng.standard_normal(z.shape)
            d /= np.linalg.norm(d)
            fd = _fd_directional(logit, z.astype(np.float64), d, h)
            an = float(g.astype(np.float64) @ d)
            assert an == pytest.approx(fd, rel=3e-2, abs=2e-3 * max(1.0, np.abs(g).sum())), (an, fd)
            if 0.02 < p < 0.98:  # away from float32 saturation
                fdp = _fd_directional(prob, z.astype(np.float64), d, h)
                anp = float(gp.astype(np.float64) @ d)
                assert anp == pytest.approx(fdp, rel=3e-2, abs=2e-3 * max(1e-3, np.abs(gp).sum()))
            checked += 1
    assert checked == 24
    # The gradients are not trivially zero.
    assert np.abs(net.logit_and_gradient(Z)[1]).max() > 1e-3


def test_torch_autograd_function(net, model):
    z0 = torch.from_numpy(model[2][0].copy())
    z = z0.clone().requires_grad_(True)
    p = lcollision.collision_probability(z, net)
    assert p.shape == () and p.dtype == torch.float32
    p.backward()
    pv, g = net.probability_and_gradient(model[2][0])
    assert p.item() == pytest.approx(pv, rel=1e-6)
    np.testing.assert_allclose(z.grad.numpy(), g, rtol=1e-6, atol=1e-9)

    # Batch [B, L], float64, inside a larger graph: d/dz of sum_i w_i p_i + ||z||^2.
    Zb = torch.from_numpy(model[2][:3].astype(np.float64)).requires_grad_(True)
    w = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    P = lcollision.collision_probability(Zb, net)
    assert P.shape == (3,) and P.dtype == torch.float64
    ((w * P).sum() + (Zb ** 2).sum()).backward()
    _, G = net.probability_and_gradient(model[2][:3])
    expected = w.numpy()[:, None] * G + 2 * Zb.detach().numpy()
    np.testing.assert_allclose(Zb.grad.numpy(), expected, rtol=1e-5, atol=1e-7)

    # Logit version, and torch.autograd.gradcheck-style agreement on one row in float64.
    zl = torch.from_numpy(model[2][1].astype(np.float64)).requires_grad_(True)
    lg = lcollision.collision_logit(zl, net)
    (g_auto,) = torch.autograd.grad(lg, zl)
    np.testing.assert_allclose(g_auto.numpy(), net.logit_and_gradient(model[2][1])[1], rtol=1e-5, atol=1e-7)

    # No grad needed: the forward value only.
    with torch.no_grad():
        assert lcollision.collision_probability(z0, net).item() == pytest.approx(pv, rel=1e-6)


def _adam(zs, penalty, steps=300, lr=0.05):
    z = zs.clone().requires_grad_(True)
    opt = torch.optim.Adam([z], lr=lr)
    for _ in range(steps):
        opt.zero_grad()
        loss = ((z - zs) ** 2).sum() + 10.0 * penalty(z)
        loss.backward()
        opt.step()
    return z.detach()


def test_torch_loop_leaves_the_colliding_region(net, space, model):
    """A user's loop: minimise ||z - z*||^2 + w relu(p(z) - 0.4) (or the logit version, for
    starts where the float32 probability is saturated at 1) with Adam."""
    logit_t = float(np.log(0.4 / 0.6))
    zs = torch.from_numpy(model[2][0].copy())
    z = _adam(zs, lambda z: torch.relu(lcollision.collision_logit(z, net) - logit_t))
    assert net.probability(model[2][0]) > 0.5
    assert net.probability(z.numpy()) < 0.5
    # Probability penalty from a start the classifier calls colliding without saturation.
    Z = space.sample_box(21, 0, 400)
    p = net.probability(Z)
    mid = np.flatnonzero((p > 0.55) & (p < 0.95))
    assert len(mid) > 0
    zs = torch.from_numpy(Z[mid[0]].copy())
    z = _adam(zs, lambda z: torch.relu(lcollision.collision_probability(z, net) - 0.4))
    assert net.probability(z.numpy()) < 0.5, (p[mid[0]], net.probability(z.numpy()))


def test_resolve_is_certified(net, space, model):
    det = lcollision.SelfCollisionDetector(space.faces, space.reference)
    starts = model[2]
    assert len(starts) >= 3
    certified = 0
    for zs in starts[:4]:
        r = lcollision.resolve(space, net, zs)
        assert r.pairs_before > 0 and r.energy_before > 0
        assert r.mesh_before.shape == r.mesh_after.shape == (space.num_vertices, 3)
        np.testing.assert_array_equal(r.mesh_before, space.decode(zs))
        np.testing.assert_array_equal(r.mesh_after, space.decode(r.z))
        assert r.distance == pytest.approx(np.linalg.norm(r.z.astype(np.float64) - zs), rel=1e-5)
        after = det.check(r.mesh_after)
        assert r.certified == (not after.colliding)
        assert r.pairs_after == after.num_pairs
        assert r.iterations > 0 and r.ms > 0 and 1 <= r.rounds <= 2
        certified += r.certified
    assert certified >= 2
    # A torch tensor is accepted (detached).
    r2 = lcollision.resolve(space, net, torch.from_numpy(starts[0].copy()).requires_grad_(True))
    assert r2.iterations == lcollision.resolve(space, net, starts[0]).iterations
    # Bounded to the box (widened to hold z*) by default.
    lo, hi = space.box
    for zs in starts[:4]:
        z = lcollision.resolve(space, net, zs).z
        assert (z >= np.minimum(lo, zs) - 1e-5).all() and (z <= np.maximum(hi, zs) + 1e-5).all()
    lcollision.resolve(space, net, starts[0], keep_in_box=False)  # the option is accepted
    # Rounds that cannot succeed: the exact fallback certifies, without it the pose fails.
    for zs in starts[:3]:
        on = lcollision.resolve(space, net, zs, max_iterations=1, max_rounds=1)
        off = lcollision.resolve(space, net, zs, max_iterations=1, max_rounds=1, exact_fallback=False)
        assert on.certified and not det.check(on.mesh_after).colliding
        assert on.fallback == (not off.certified)
        assert on.exact_checks >= off.exact_checks
        # The fallback moves some of the domains (local) or all of them (whole segment).
        whole = lcollision.resolve(space, net, zs, max_iterations=1, max_rounds=1,
                                   local_fallback=False)
        assert whole.certified and not det.check(whole.mesh_after).colliding
        assert whole.fallback == on.fallback
        if on.fallback:
            assert 1 <= on.fallback_domains <= whole.fallback_domains
        else:
            assert on.fallback_domains == whole.fallback_domains == 0
        # The push fallback's answer is kept only when it moves the mesh less.
        nopush = lcollision.resolve(space, net, zs, max_iterations=1, max_rounds=1,
                                    push_fallback=False)
        assert not nopush.pushed and (on.fallback or not on.pushed)
        moved = lambda r: np.linalg.norm(r.mesh_after - r.mesh_before, axis=1).mean()
        assert moved(on) <= moved(nopush) + 1e-12
        if not on.pushed:
            assert np.array_equal(on.z, nopush.z)
    # anchor: a free code takes the default anchor's place in the fallback (the answer on the
    # segment from the rounds' point to it), a colliding one is passed over.
    Z = space.sample_box(31, 0, 200)
    free = next(z for z in Z if not det.check(space.decode(z)).colliding)
    opts = dict(max_iterations=1, max_rounds=1, exact_refine=False, local_fallback=False,
                push_fallback=False)
    anchored = 0
    for zs in starts[:3]:
        rounds = lcollision.resolve(space, net, zs, exact_fallback=False, **opts)
        plain = lcollision.resolve(space, net, zs, **opts)
        a = lcollision.resolve(space, net, zs, anchor=free, **opts)
        assert a.certified and not det.check(a.mesh_after).colliding
        assert a.given_anchor == a.fallback and not plain.given_anchor
        if a.fallback:
            anchored += 1
            d = free.astype(np.float64) - rounds.z
            t = np.dot(a.z - rounds.z, d) / np.dot(d, d)
            assert 0 < t <= 1 + 1e-6
            assert np.linalg.norm(a.z - (rounds.z + t * d)) < 1e-4 * (1 + np.linalg.norm(d))
        c = lcollision.resolve(space, net, zs, anchor=starts[-1], **opts)
        assert not c.given_anchor and np.array_equal(c.z, plain.z)
    assert anchored >= 1
    with pytest.raises(ValueError):
        lcollision.resolve(space, net, starts[0], anchor=np.full(space.latent_dim, np.nan, np.float32))
    # The mesh metric is accepted, certifies, and another name is a ValueError.
    m = lcollision.resolve(space, net, starts[0], metric="mesh")
    assert m.certified == (not det.check(m.mesh_after).colliding)
    with pytest.raises(ValueError, match="unknown response metric"):
        lcollision.resolve(space, net, starts[0], metric="euclid")


def test_resolve_agrees_with_cli(cli, net, space, model, tmp_path):
    lcollision.set_threads(1)  # as the CLI (--threads 1): same float32 sums
    out = tmp_path / "resp"
    r = subprocess.run([cli, "resolve", "--model", model[0], "--detector", model[1], "--random", "3",
                        "--seed", "12", "--out", str(out), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    poses = json.loads((out / "poses.json").read_text())
    poses = poses["poses"] if isinstance(poses, dict) else poses
    assert len(poses) >= 1
    for p in poses:
        zs = space.sample_box(12, int(p["id"]), 1)[0]
        res = lcollision.resolve(space, net, zs)
        assert res.certified == p["certified"]
        assert res.iterations == p["iterations"]
        assert res.rounds == p["rounds"]
        assert res.pairs_before == p["pairs_before"] and res.pairs_after == p["pairs_after"]
        assert res.distance == pytest.approx(p["distance"], rel=1e-9)
        assert res.energy_after == pytest.approx(p["energy_after"], rel=1e-9, abs=1e-300)


def _read_obj_vertices(path):
    return np.array([[float(t) for t in line.split()[1:4]]
                     for line in open(path) if line.startswith("v ")], dtype=np.float64)


def test_keep_input_detail_agrees_with_cli(cli, net, space, model, tmp_path):
    lcollision.set_threads(1)  # as the CLI (--threads 1): same float32 sums
    det = lcollision.SelfCollisionDetector(space.faces, space.reference)
    extent = np.ptp(space.reference, axis=0).max()
    rng = np.random.default_rng(5)
    inputs = tmp_path / "walk"
    inputs.mkdir()
    cases = []
    for i, zs in enumerate(model[2][:4]):
        # The input: a colliding decoded pose with detail the decoder cannot give back, away
        # from the reference.
        base = space.decode(zs)
        V = base + 0.01 * extent * rng.standard_normal(base.shape) + np.array([0.4, -0.3, 0.2]) * extent
        assert det.check(V).colliding
        with open(inputs / f"w{i}.obj", "w") as f:
            f.writelines(f"v {x!r} {y!r} {z!r}\n" for x, y, z in V)
            f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in space.faces)
        a = lcollision.keep_input_detail(space, net, V)
        assert a["certified"] and a["frame"] == "input"
        assert not det.check(a["mesh"]).colliding and a["pairs"] == 0 and a["energy"] == 0
        # The plain response's answer with the detail released (the other candidate): every
        # vertex is A + w R, w in [0, 1], detail the |R|-weighted mean of w.
        z_star = space.encode(V)
        r = lcollision.resolve(space, net, z_star)
        offset = V.mean(axis=0) - space.reference.mean(axis=0)
        A, R = r.mesh_after + offset, V - (r.mesh_before + offset)
        norms = np.linalg.norm(R, axis=1)
        drift = lambda m: np.linalg.norm(m - V, axis=1).mean()
        if a["by_residual"]:
            # All the detail kept: the input moved by decode(z) - decode(z*), and it moves the
            # input no more than the plain response does.
            assert a["detail"] == 1
            moved = space.decode(a["z"]) + offset - (r.mesh_before + offset)
            np.testing.assert_allclose(a["mesh"], V + moved, atol=1e-9 * extent)
            assert drift(a["mesh"]) <= drift(A) + 1e-12
        else:
            D = a["mesh"] - A
            w = (D * R).sum(axis=1) / np.maximum((R * R).sum(axis=1), 1e-300)
            np.testing.assert_allclose(D, w[:, None] * R, atol=1e-9 * extent)
            assert (w > -1e-9).all() and (w < 1 + 1e-9).all()
            assert a["detail"] == pytest.approx((w * norms).sum() / norms.sum(), abs=1e-6)
            np.testing.assert_array_equal(a["z"], r.z)
        assert 0 < a["detail"] <= 1
        cases.append((V, r, a))
    assert any(a["by_residual"] for _, _, a in cases)
    # The CLI's resolve --input --keep-detail gives the same meshes and figures. A colliding
    # input whose decode is already free and whose answer is the plain one's: "free_decode".
    out = tmp_path / "resp"
    p = subprocess.run([cli, "resolve", "--model", model[0], "--detector", model[1], "--input", str(inputs),
                        "--keep-detail", "--out", str(out), "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    poses = json.loads((out / "poses.json").read_text())
    poses = poses["poses"] if isinstance(poses, dict) else poses
    summary = json.loads((out / "summary.json").read_text())
    assert [q["id"] for q in poses] == [f"w{i}" for i in range(len(cases))]
    for q, (V, r, a) in zip(poses, cases):
        assert q["certified"] and q["frame"] == "input"
        assert q["detail"] == pytest.approx(a["detail"], rel=1e-9)
        assert q["by_residual"] == a["by_residual"]
        assert q["exact_checks"] == a["exact_checks"]
        assert q["solver_status"] == a["solver_status"] != "free_start"
        np.testing.assert_array_equal(_read_obj_vertices(out / f"{q['id']}_out.obj"), a["mesh"])
        np.testing.assert_array_equal(_read_obj_vertices(out / f"{q['id']}_in.obj"), V)
    n = len(cases)
    assert summary["by_residual_rate"] == pytest.approx(sum(a["by_residual"] for _, _, a in cases) / n)
    assert summary["free_decode_rate"] == pytest.approx(sum(q["solver_status"] == "free_decode" for q in poses) / n)
    assert summary["free_start_rate"] == 0
    assert summary["certified_by_rounds_rate"] + summary["fallback_rate"] + summary["free_decode_rate"] == \
        pytest.approx(summary["certified_rate"])
    # --sequence: each frame's fallback anchored at the previous frame's answer, then the
    # corrections smoothed over the frames (--smooth 1, the default); a Python loop passing each
    # answer's z on as the next one's anchor, then smooth_corrections, is the same.
    seq = tmp_path / "seq"
    p = subprocess.run([cli, "resolve", "--model", model[0], "--detector", model[1], "--input", str(inputs),
                        "--keep-detail", "--sequence", "--out", str(seq), "--json"], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    seq_poses = json.loads((seq / "poses.json").read_text())
    prev, chain = None, []
    for q, (V, _, _) in zip(seq_poses, cases):
        a = lcollision.keep_input_detail(space, net, V, anchor=prev)
        assert q["by_residual"] == a["by_residual"]
        chain.append(a)
        prev = a["z"] if a["certified"] else None
    assert any(q["given_anchor"] for q in seq_poses)  # the chain's anchor was used
    ins = np.stack([_read_obj_vertices(seq / f"{q['id']}_in.obj") for q in seq_poses])
    det = lcollision.SelfCollisionDetector(space.faces, space.reference)
    sm = lcollision.smooth_corrections(det, ins, np.stack([a["mesh"] for a in chain]),
                                       np.array([a["certified"] for a in chain]), sigma=1.0)
    for t, q in enumerate(seq_poses):
        np.testing.assert_array_equal(_read_obj_vertices(seq / f"{q['id']}_out.obj"), sm["answers"][t])
        assert q["exact_checks"] == chain[t]["exact_checks"] + sm["exact_checks"][t]
        assert q["smoothed"] == sm["changed"][t]
    assert json.loads(p.stdout)["sequence"]["frames"] == len(cases)
    assert json.loads(p.stdout)["sequence"]["smooth"]["frames_changed"] == sm["changed"].sum() > 0
    V = cases[0][0]
    # A collision-free input is its own answer.
    free = lcollision.keep_input_detail(space, net, space.reference)
    assert free["certified"] and free["detail"] == 1 and free["exact_checks"] == 0
    np.testing.assert_array_equal(free["mesh"], space.reference)
    np.testing.assert_array_equal(free["z"], space.encode(space.reference))  # its code
    # Argument errors name the argument.
    with pytest.raises(ValueError, match="vertices"):
        lcollision.keep_input_detail(space, net, V[:-1])
    with pytest.raises(ValueError, match="max_rechecks"):
        lcollision.keep_input_detail(space, net, V, max_rechecks=-1)


def test_learned_errors(net, space, model, tmp_path):
    L = space.latent_dim
    with pytest.raises(ValueError, match=rf"z: has {L + 1} coordinates, expected the latent size {L}"):
        net.probability(np.zeros(L + 1, dtype=np.float32))
    with pytest.raises(ValueError, match="z: dtype must be float32 or float64"):
        space.decode(np.zeros(L, dtype=np.int32))
    with pytest.raises(ValueError, match="z: shape"):
        net.logit_and_gradient(np.zeros((1, 1, L), dtype=np.float32))
    with pytest.raises(ValueError, match="z: must be C-contiguous"):
        space.decode(np.zeros((L, 3), dtype=np.float32).T)
    bad = np.zeros(L, dtype=np.float32)
    bad[2] = np.nan
    with pytest.raises(ValueError, match="z: not a finite float32 value .* at coordinate 2"):
        net.probability_and_gradient(bad)
    with pytest.raises(ValueError, match="z: not a finite float32 value"):
        lcollision.resolve(space, net, bad)
    with pytest.raises(ValueError, match="z: not a finite float32 value"):  # finite, beyond float32
        net.probability(np.full(L, 1e300))
    with pytest.raises(ValueError, match="z: resolve takes one code"):
        lcollision.resolve(space, net, np.zeros((2, L), dtype=np.float32))
    with pytest.raises(ValueError, match="vertices: has 3 vertices"):
        space.encode(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="z: dtype must be floating point"):
        lcollision.collision_probability(torch.zeros(L, dtype=torch.int64), net)
    with pytest.raises(ValueError, match="z: expected a torch.Tensor"):
        lcollision.collision_probability(np.zeros(L, dtype=np.float32), net)
    with pytest.raises(ValueError):  # unknown algorithm (lcol::InvalidArgument)
        lcollision.resolve(space, net, model[2][0], algorithm="newton")
    with pytest.raises(OSError):
        lcollision.PoseSpace(str(tmp_path / "no_model"))
    with pytest.raises(OSError):
        lcollision.Detector(str(tmp_path / "no_detector.pt"))
    with pytest.raises(ValueError):  # TopologyError: trained for another latent size
        lcollision.Detector(model[1], latent_dim=L + 1)
    assert space.encode(np.zeros((0, space.num_vertices, 3))).shape == (0, L)  # empty batch
    assert space.decode(np.zeros((0, L), dtype=np.float32)).shape == (0, space.num_vertices, 3)
    with pytest.raises(ValueError, match="path: contains a NUL byte"):
        lcollision.Detector(model[1] + "\0.extra")
    with pytest.raises(ValueError, match="model_dir: contains a NUL byte"):
        lcollision.PoseSpace(model[0] + "\0x")
    with pytest.raises(OSError, match="is a folder"):
        lcollision.Detector(str(tmp_path))
    with pytest.raises(ValueError, match="latent_dim: must be >= 0"):
        lcollision.Detector(model[1], latent_dim=-3)
    for n in (0, -3, 2000):
        with pytest.raises(ValueError, match="n: must be in 1..1024"):
            lcollision.set_threads(n)
    # A detector of another model is refused, as the CLI refuses it: the same folder with one
    # byte more in its reference has another fingerprint.
    other = tmp_path / "other_model"
    shutil.copytree(model[0], other)
    with open(other / "reference.obj", "a") as f:
        f.write("# another model\n")
    other_space = lcollision.PoseSpace(str(other))
    with pytest.raises(ValueError, match="trained for another model"):
        lcollision.Cascade(other_space, net, 0.3, 0.7)
    with pytest.raises(ValueError, match="trained for another model"):
        lcollision.resolve(other_space, net, model[2][0])
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a detector")
    with pytest.raises(ValueError, match="junk.pt: not an lcollision detector"):  # bad input, not RuntimeError
        lcollision.Detector(str(junk))


def test_example_fit_pose(model):
    """examples/fit_pose.py runs and ends collision-free by the exact detector."""
    import sys
    here = os.path.dirname(os.path.abspath(__file__))
    script = os.path.join(here, "..", "..", "examples", "fit_pose.py")
    r = subprocess.run([sys.executable, script, "--model", model[0], "--detector", model[1]],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    assert "PyTorch fit: collision-free (exact detector)" in r.stdout, r.stdout
    assert "lcollision.resolve: certified True" in r.stdout, r.stdout
