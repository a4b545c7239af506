"""Issue 17: what a pass over the integrated model's beam state costs on this machine, and whether two threads help.

The 8-arm integrated benchmark (``bench_integrated.py``) holds its beam state as one float64 array (8 arms x 44 rows
x 40 000 samples = 113 MB) and makes a handful of elementwise passes over it (vibration lines and tip/tilt
corrections added, atmosphere added, moments for the rms, period means for the FSU). Those passes are outside the
FLOP floor. This script measures, on arrays of exactly that size, in one run:

1. one pass of each kind, serial over the 8 arms and on a pool of 2 threads over the arms: read (row sums as a
   BLAS matrix-vector product), write (fill), read-modify-write (``+=``), and the page faults of a freshly
   allocated array (one write per 4 KiB page; the first such allocation of the process is reported apart: on a
   virtual machine it also maps guest memory the host had not backed yet);
2. for comparison, a compute-bound kernel on the same 2 threads: two DGEMMs 1500^3, serial vs pooled.

If a pooled pass takes as long as the serial one while the DGEMMs halve, that pass does not gain from the second
core and costs its serial time in the 2-thread wall time. Measured here (issue 17 note, 2026-12-20): writes,
read-modify-writes and page faults gain ~1.7x, the BLAS row sums (the rms moments) none (0.94), DGEMM 1.85-1.99x;
the process's first 113 MB of fresh memory costs ~0.25-0.3 s of page faults (guest memory being backed), later
fresh arrays ~15 ms.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tests/benchmarks/bench_memory_passes.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

SHAPE = (8, 44, 40_000)        # arms x beam-state rows x samples (10 s at 4 kHz)


def best(fn, repeat: int) -> float:
    """Median wall time [s] of ``repeat`` calls of ``fn``."""
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return float(np.median(t))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    t0 = time.perf_counter()
    first = np.empty(SHAPE)
    first.reshape(-1)[::512] = 1.0
    t_first = time.perf_counter() - t0
    z = np.random.default_rng(0).standard_normal(SHAPE)
    ones = np.ones(SHAPE[-1])
    pool = ThreadPoolExecutor(2)

    def arms(op):
        return (lambda: [op(i) for i in range(SHAPE[0])]), (lambda: list(pool.map(op, range(SHAPE[0]))))

    kinds = {"read (row sums, dgemv)": lambda i: z[i] @ ones,
             "write (fill)": lambda i: z[i].fill(1.0),
             "read-modify-write (+=)": lambda i: z[i].__iadd__(1.0)}
    mb = z.nbytes / 1e6
    print(f"beam state {SHAPE} float64 = {mb:.0f} MB; BLAS threads {os.environ.get('OPENBLAS_NUM_THREADS', 'default')}"
          f", {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print(f"first fresh {mb:.0f} MB array of the process, one write per 4 KiB page: {t_first * 1e3:.1f} ms")
    for name, op in kinds.items():
        serial, pooled = arms(op)
        pooled()                                        # the pool's threads started
        ts, tp = best(serial, args.repeat), best(pooled, args.repeat)
        print(f"  {name:30s} serial {ts * 1e3:6.1f} ms ({mb / ts / 1e3:5.1f} GB/s)   2 threads {tp * 1e3:6.1f} ms"
              f"   serial / 2 threads = {ts / tp:.2f}")
    # a fresh 113 MB array per call (above glibc's largest mmap threshold, 32 MB: new pages every time, as the
    # simulator's output array gets in every run), one write per 4 KiB page of each arm's slice
    def fresh(pooled: bool):
        y = np.empty(SHAPE)
        touch = lambda i: y[i].reshape(-1).__setitem__(slice(None, None, 512), 1.0)  # noqa: E731
        list(pool.map(touch, range(SHAPE[0]))) if pooled else [touch(i) for i in range(SHAPE[0])]

    fresh(True)
    ts, tp = best(lambda: fresh(False), args.repeat), best(lambda: fresh(True), args.repeat)
    print(f"  {'page faults of a fresh array':30s} serial {ts * 1e3:6.1f} ms {'':15s} 2 threads {tp * 1e3:6.1f} ms"
          f"   serial / 2 threads = {ts / tp:.2f}")
    a = np.random.default_rng(1).standard_normal((1500, 1500))

    def gemm(_i):
        return a @ a

    serial, pooled = (lambda: [gemm(i) for i in range(2)]), (lambda: list(pool.map(gemm, range(2))))
    pooled()
    ts, tp = best(serial, args.repeat), best(pooled, args.repeat)
    print(f"  {'two DGEMMs 1500^3 (compute)':30s} serial {ts * 1e3:6.1f} ms   2 threads {tp * 1e3:6.1f} ms"
          f"   serial / 2 threads = {ts / tp:.2f}")
    pool.shutdown()


if __name__ == "__main__":
    main()
