"""Exact self-collision through the binding: agreement with the C++ CLI on SCAPE, batch ==
loop, known answers on tiny meshes, and argument errors."""

import json
import subprocess
import threading

import numpy as np
import pytest

import lcollision


# Two triangles that share no vertex; the second pierces the first (tri 1 crosses the
# plane z = 0 inside tri 0) or, shifted by +5 in x, misses it.
def two_triangles(shift=0.0):
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],
                  [0.5 + shift, 0.5, -1], [0.5 + shift, 0.5, 1], [1.5 + shift, 0.5, 1]], dtype=np.float64)
    F = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int32)
    return V, F


def test_two_triangles_known_answer():
    V, F = two_triangles()
    det = lcollision.SelfCollisionDetector(F)  # no reference: built on the first pose
    assert det.num_vertices is None
    r = det.check(V)
    assert det.num_vertices == 6 and det.num_faces == 2
    assert r.colliding and r.num_pairs == 1
    assert r.pairs.dtype == np.int64 and r.pairs.tolist() == [[0, 1]]
    assert r.depths.shape == (1,) and r.depths[0] > 0
    # Algorithm 1: PD^2 / 6 on each of the 6 vertices; energy = PD^2.
    np.testing.assert_allclose(r.vertex_energy, np.full(6, r.depths[0] ** 2 / 6), rtol=1e-12)
    assert r.energy == pytest.approx(r.depths[0] ** 2, rel=1e-12)
    # The depth: the smallest translation separating them. Pushing tri 1 up by 1 along z
    # separates them (its lowest point is at z = -1), so PD <= 1.
    assert r.depths[0] <= 1.0 + 1e-12
    assert det.collides(V) is True

    Vfree, _ = two_triangles(shift=5.0)
    r2 = det.check(Vfree)
    assert not r2.colliding and r2.pairs.shape == (0, 2) and r2.depths.shape == (0,)
    assert r2.energy == 0.0 and not r2.vertex_energy.any()
    assert det.collides(Vfree) is False
    batch = det.check(np.stack([V, Vfree]))
    assert [b.num_pairs for b in batch] == [1, 0]
    assert det.collides(np.stack([V, Vfree])).tolist() == [True, False]


def test_scape_agrees_with_cli(cli, scape_dir, scape, scape_detector):
    out = subprocess.run([cli, "check", "--json", scape_dir], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    poses, faces, files = scape
    assert len(rows) == len(files) == poses.shape[0] == 71
    assert poses.shape[1:] == (2161, 3) and faces.shape == (4318, 3)
    results = scape_detector.check(poses)
    by_file = {r["file"]: r for r in rows}
    colliding = 0
    for f, res in zip(files, results):
        c = by_file[f]
        assert c["colliding"] == res.colliding, f
        assert c["pairs"] == res.num_pairs, f
        assert res.energy == pytest.approx(c["energy"], rel=1e-12, abs=0.0), f
        colliding += res.colliding
    assert colliding >= 1  # SCAPE has self-colliding poses (8 and 71): the test compares something


def test_batch_equals_loop(scape, scape_detector):
    poses = scape[0]
    batch = scape_detector.check(poses)
    flags = scape_detector.collides(poses)
    assert flags.dtype == np.bool_ and flags.shape == (poses.shape[0],)
    for i, b in enumerate(batch):
        one = scape_detector.check(poses[i])
        np.testing.assert_array_equal(b.pairs, one.pairs)
        np.testing.assert_array_equal(b.depths, one.depths)
        np.testing.assert_array_equal(b.vertex_energy, one.vertex_energy)
        assert b.energy == one.energy
        assert flags[i] == one.colliding == scape_detector.collides(poses[i])
        assert b.vertex_energy.sum() == pytest.approx(b.energy, rel=1e-9, abs=1e-300)
        if b.colliding:
            assert (b.pairs[:, 0] < b.pairs[:, 1]).all() and (b.depths >= 0).all()


def test_reference_does_not_change_results(scape, scape_detector):
    poses, faces, _ = scape
    other = lcollision.SelfCollisionDetector(faces, poses[7])
    for i in (0, 7, 70):
        a, b = scape_detector.check(poses[i]), other.check(poses[i])
        np.testing.assert_array_equal(a.pairs, b.pairs)
        assert a.energy == b.energy


def test_threads_share_a_detector(scape, scape_detector):
    poses = scape[0][:8]
    expected = [scape_detector.check(p).energy for p in poses]
    got = [None] * len(poses)

    def work(i):
        got[i] = scape_detector.check(poses[i]).energy

    ts = [threading.Thread(target=work, args=(i,)) for i in range(len(poses))]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert got == expected


def test_check_releases_the_gil(scape, scape_detector):
    """With a huge switch interval the main thread gets the GIL back during the worker's long
    check() only if the call releases it: main wakes while the worker is still inside C++."""
    import sys
    import time
    poses = np.ascontiguousarray(np.concatenate([scape[0]] * 3))  # 213 poses, well over 50 ms
    done = threading.Event()

    def work():
        scape_detector.check(poses)
        done.set()

    old = sys.getswitchinterval()
    sys.setswitchinterval(1000.0)
    try:
        t = threading.Thread(target=work)
        t0 = time.perf_counter()
        t.start()
        time.sleep(0.005)
        woke_while_running = not done.is_set()
        woke_after = time.perf_counter() - t0
        t.join()
        total = time.perf_counter() - t0
    finally:
        sys.setswitchinterval(old)
    assert woke_while_running, (woke_after, total)


def test_read_mesh_matches_family(scape_dir, scape):
    poses, faces, files = scape
    V, F = lcollision.read_mesh(files[3])
    np.testing.assert_array_equal(V, poses[3])
    np.testing.assert_array_equal(F, faces)


# --- bad arguments: ValueError naming the argument, never a crash ---

def test_bad_vertices():
    V, F = two_triangles()
    det = lcollision.SelfCollisionDetector(F, V)
    cases = [
        (V.astype(np.float32), "dtype must be float64"),
        (V[:, :2].copy(), "shape"),
        (V[:4].copy(), "expected 6"),
        (np.asfortranarray(V), "C-contiguous"),
        (np.stack([V, V])[:, ::-1, :], "C-contiguous"),
        (V.ravel(), "shape"),
        (np.zeros((2, 2, 6, 3)), "shape"),
        (V.tolist(), "numpy array"),
    ]
    for arg, msg in cases:
        for call in (det.check, det.collides):
            with pytest.raises(ValueError, match="vertices") as e:
                call(arg)
            assert msg in str(e.value), (msg, str(e.value))
    # An empty batch (as PoseSpace.decode gives one) has an empty answer, as encode / decode do.
    assert det.check(np.zeros((0, 6, 3))) == []
    empty = det.collides(np.zeros((0, 6, 3)))
    assert empty.shape == (0,) and empty.dtype == bool
    with pytest.raises(ValueError, match="vertices: .*expected 6"):  # still checked against #V
        det.check(np.zeros((0, 5, 3)))
    Vn = V.copy()
    Vn[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"vertices: non-finite coordinate nan at vertex 4"):
        det.check(Vn)
    Vi = np.stack([V, V])
    Vi[1, 2, 0] = np.inf
    with pytest.raises(ValueError, match=r"vertices: non-finite .* pose 1, vertex 2"):
        det.check(Vi)


def test_bad_faces_and_reference():
    V, F = two_triangles()
    with pytest.raises(ValueError, match="faces: dtype must be an integer"):
        lcollision.SelfCollisionDetector(F.astype(np.float64), V)
    with pytest.raises(ValueError, match=r"faces: shape must be \[F, 3\]"):
        lcollision.SelfCollisionDetector(F[:, :2].copy(), V)
    with pytest.raises(ValueError, match="faces: index -1"):
        lcollision.SelfCollisionDetector(np.array([[0, 1, -1]]), V)
    with pytest.raises(ValueError, match="faces: index 9 out of range"):
        lcollision.SelfCollisionDetector(np.array([[0, 1, 9]]), V)
    with pytest.raises(ValueError, match="faces: index 9 out of range"):
        lcollision.SelfCollisionDetector(np.array([[0, 1, 9]])).check(V)
    with pytest.raises(ValueError, match="faces: index 9223372036854775813 of face 0 out of range"):
        lcollision.SelfCollisionDetector(np.array([[0, 1, 2**63 + 5]], dtype=np.uint64), V)
    with pytest.raises(ValueError, match="faces: must be C-contiguous"):
        lcollision.SelfCollisionDetector(np.asfortranarray(np.array([[0, 1, 2], [3, 4, 5]])), V)
    with pytest.raises(ValueError, match="faces: expected a numpy array"):
        lcollision.SelfCollisionDetector([[0, 1, 2]], V)
    with pytest.raises(ValueError, match="reference: must be one pose"):
        lcollision.SelfCollisionDetector(F, np.stack([V, V]))
    with pytest.raises(ValueError, match="reference: dtype"):
        lcollision.SelfCollisionDetector(F, V.astype(np.float32))


def test_io_errors(tmp_path):
    with pytest.raises(OSError):
        lcollision.read_mesh(str(tmp_path / "missing.obj"))
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises(ValueError, match="bad.obj"):
        lcollision.read_mesh(str(bad))
    with pytest.raises(ValueError, match="path: contains a NUL byte"):  # not a shorter path
        lcollision.read_mesh(str(bad) + "\0.txt")
    with pytest.raises(ValueError, match="folder: contains a NUL byte"):
        lcollision.load_family(str(tmp_path) + "\0x")


# A unit sheet at z = 0 and a vertical card over its middle centred at height h, half a unit
# tall: they cross for |h| < 0.5 (the C++ test's scene, tests/response/test_sequence.cpp).
def sheet_and_card(h):
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                  [0.25, 0.5, h - 0.5], [0.75, 0.5, h - 0.5], [0.75, 0.5, h + 0.5], [0.25, 0.5, h + 0.5]],
                 dtype=np.float64)
    F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], dtype=np.int32)
    return V, F


def test_smooth_corrections_known_values_and_errors():
    frames = [sheet_and_card(0.3 if t == 3 else 1.5)[0] for t in range(7)]
    F = sheet_and_card(0)[1]
    I = np.stack(frames)
    A = I.copy()
    A[3, 4:, 2] += 0.3  # frame 3's answer lifts the card clear of the sheet
    ok = np.ones(7, dtype=bool)
    det = lcollision.SelfCollisionDetector(F, I[0])
    assert det.collides(I[3]) and not det.collides(A[3])
    s = lcollision.smooth_corrections(det, I, A, ok, sigma=1.0, passes=1)
    assert s["answers"].shape == (7, 8, 3) and s["changed"].dtype == bool
    # One pass: frame t != 3 takes g(t-3) / (its window's weight sum) of the lift, frame 3
    # half the way from its lift to the filtered 0.3 / w (the full way collides, and releasing
    # its colliding faces releases every vertex: 2 checks, then 1 for the half).
    g = lambda k: np.exp(-0.5 * k * k)
    for t in range(7):
        w = sum(g(u - t) for u in range(max(0, t - 3), min(6, t + 3) + 1))
        lift = 0.3 + 0.5 * (0.3 / w - 0.3) if t == 3 else 0.3 * g(t - 3) / w
        np.testing.assert_allclose(s["answers"][t, 4:, 2] - I[t, 4:, 2], lift, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(s["answers"][t, :4], I[t, :4])  # the sheet is not moved
    assert s["changed"].all()
    assert s["exact_checks"].tolist() == [1, 1, 1, 3, 1, 1, 1]
    assert not det.collides(s["answers"]).any()
    # An uncertified frame is left as it is.
    ok[3] = False
    u = lcollision.smooth_corrections(det, I, A, ok)
    np.testing.assert_array_equal(u["answers"][3], A[3])
    assert not u["changed"][3] and u["exact_checks"][3] == 0
    with pytest.raises(ValueError, match="certified"):
        lcollision.smooth_corrections(det, I, A, np.ones(6, dtype=bool))
    with pytest.raises(ValueError, match="certified"):
        lcollision.smooth_corrections(det, I, A, np.ones(7))
    with pytest.raises(ValueError, match="answers"):
        lcollision.smooth_corrections(det, I, A[:5], np.ones(7, dtype=bool))
    with pytest.raises(ValueError, match="inputs"):
        lcollision.smooth_corrections(det, I[0], A, np.ones(7, dtype=bool))
    with pytest.raises(ValueError, match="sigma"):
        lcollision.smooth_corrections(det, I, A, np.ones(7, dtype=bool), sigma=0)
    with pytest.raises(ValueError, match="release_rechecks"):
        lcollision.smooth_corrections(det, I, A, np.ones(7, dtype=bool), release_rechecks=-1)
    with pytest.raises(ValueError, match="passes"):
        lcollision.smooth_corrections(det, I, A, np.ones(7, dtype=bool), passes=0)
