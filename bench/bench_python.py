#!/usr/bin/env python3
"""Overhead of the Python binding against the C++ call: exact self-collision of a batch of 100
SCAPE poses (the 71 poses, cycled), all in one run and one process.

  python loop : for V in batch: det.check(V)       (argument checks, copy, result arrays)
  C++ loop    : the same detect() calls timed inside C++ (det._time_detect, parallel=False)
  python batch: det.check(batch)                   (detect_many, TBB-parallel)
  C++ batch   : detect_many timed inside C++       (det._time_detect, parallel=True)

Times are CPU times (loops: the calling thread's, batches: the process's), so that preemption
on a loaded machine does not enter them; wall times are printed too. Rounds alternate the
variants; medians over rounds, and the ratio python / C++ (1.00 = no overhead). Per-pose
figures are batch time / batch size, i.e. means: the two self-colliding SCAPE poses (8, 71;
depths and energies) cost far more than the others, so they are above the median `ms` that
`lcollision check` reports.

    PYTHONPATH=build/python /usr/bin/python3 bench/bench_python.py [--data ../shared/data/scape] [--rounds 21]
"""
import argparse
import os
import statistics
import time

import numpy as np

import lcollision


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(here, "..", "..", "shared", "data", "scape"))
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=21)
    a = ap.parse_args()

    poses, faces, _ = lcollision.load_family(a.data)
    batch = np.ascontiguousarray(poses[np.arange(a.batch) % poses.shape[0]])
    det = lcollision.SelfCollisionDetector(faces, poses[0])
    det.check(batch)  # warm up (pages, TBB threads)

    cpu = {"python loop": [], "C++ loop": [], "python batch": [], "C++ batch": []}
    wall = {k: [] for k in cpu}
    for _ in range(a.rounds):
        w, c = time.perf_counter(), time.thread_time()
        for V in batch:
            det.check(V)
        cpu["python loop"].append(time.thread_time() - c)
        wall["python loop"].append(time.perf_counter() - w)
        cpu["C++ loop"].append(det._time_detect(batch, 1, False, "thread"))
        wall["C++ loop"].append(det._time_detect(batch, 1, False, "wall"))
        w, c = time.perf_counter(), time.process_time()
        det.check(batch)
        cpu["python batch"].append(time.process_time() - c)
        wall["python batch"].append(time.perf_counter() - w)
        cpu["C++ batch"].append(det._time_detect(batch, 1, True, "process"))
        wall["C++ batch"].append(det._time_detect(batch, 1, True, "wall"))

    med = {k: statistics.median(v) for k, v in cpu.items()}
    wmed = {k: statistics.median(v) for k, v in wall.items()}
    print(f"SCAPE: {poses.shape[1]} vertices, {faces.shape[0]} faces; batch of {a.batch} poses; "
          f"median of {a.rounds} rounds")
    for k in cpu:
        print(f"  {k:13s} CPU {1e3 * med[k]:8.2f} ms per batch, {1e3 * med[k] / a.batch:6.3f} ms per pose (mean)"
              f"   wall {1e3 * wmed[k]:8.2f} ms")
    print(f"binding overhead, one pose per call (CPU): {med['python loop'] / med['C++ loop']:.3f}x "
          f"({1e6 * (med['python loop'] - med['C++ loop']) / a.batch:+.1f} us per call)")
    print(f"binding overhead, one batch call (CPU):    {med['python batch'] / med['C++ batch']:.3f}x")
    print(f"  (wall: {wmed['python loop'] / wmed['C++ loop']:.3f}x per call, "
          f"{wmed['python batch'] / wmed['C++ batch']:.3f}x per batch)")

    # The fixed cost of one call, where detection itself is almost free: two triangles.
    V2 = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, -1], [0.5, 0.5, 1], [1.5, 0.5, 1]], dtype=np.float64)
    det2 = lcollision.SelfCollisionDetector(np.array([[0, 1, 2], [3, 4, 5]]), V2)
    n = 20000
    py_t, cc_t = [], []
    for _ in range(5):
        c = time.thread_time()
        for _ in range(n):
            det2.check(V2)
        py_t.append(time.thread_time() - c)
        cc_t.append(det2._time_detect(V2[None], n, False, "thread"))
    print(f"fixed cost per check() call (2-triangle mesh, 1 colliding pair, CPU): python "
          f"{1e6 * statistics.median(py_t) / n:.2f} us, C++ detect() {1e6 * statistics.median(cc_t) / n:.2f} us")


if __name__ == "__main__":
    main()
