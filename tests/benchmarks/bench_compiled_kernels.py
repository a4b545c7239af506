"""Issue 17: would compiled kernels (numba) move the eight-UT-arm integrated model towards 50x real time?

The two largest parts of the model on two threads are the structure (reduced UT plant through the LOM, 8 arms,
10 s at 4 kHz after a preroll) and the FSU coupling's per-node transcendentals. This benchmark measures, in one run
on this machine, numpy/BLAS (what the project ships) against the natural numba formulation of each:

1. the coupling's float32 cos and sin on one chunk of the FSU's work shape (432 polar nodes x 303 samples, the
   polar quadrature of the shipped config and ``chunk_elements`` = 2^17): numpy's SIMD ufuncs against a numba
   loop (``np.cos``/``np.sin`` per element; no SVML on this machine, so the loop calls libm);
2. the structure: :class:`imod.structure.simulate.ModalSimulator` (lifted chunks of 8 samples, the chunk-boundary
   scan and one output GEMM per panel, ``layout="state"``) against a per-sample modal recursion compiled by numba
   (the complex modes ζ_{k+1} = μ ζ_k + b·u_k, in place on a 1024-sample block of BLAS-computed input terms) and
   one BLAS GEMM [C D] [ζ; u] per block written straight into the result (no lifting, no transposition), arms
   split over the threads (``nogil``). Both start from rest before the same preroll and return the same samples;
   their largest difference relative to the largest output is printed (rounding only).

Medians of ``--repeat`` runs, old and new alternating. numba is a benchmark-only install, not a dependency of imod
(nothing in ``workflow/`` imports it)::

    python3 -m venv /tmp/numba-venv && /tmp/numba-venv/bin/pip install numba==0.68.1 numpy==2.4.6

The benchmark appends that venv's site-packages (``--numba-site``, default ``$IMOD_NUMBA_SITE`` or
``/tmp/numba-venv/lib/python3.11/site-packages``) to ``sys.path`` after the project's own (so numpy stays the
project's; numba 0.68.1 supports numpy < 2.6). Needs ``results/telescopes/UT/structure/plant_reduced.nc`` and
``results/telescopes/UT/optics/lom.nc`` (``snakemake --cores 2`` of those two files).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tests/benchmarks/bench_compiled_kernels.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from imod.integrated.model import folded_structure_system
from imod.io.netcdf import read_dataset
from imod.pipeline.integrated import build_arms
from imod.structure.simulate import ModalSimulator, real_modal_form

NUMBA_SITE = os.environ.get("IMOD_NUMBA_SITE", "/tmp/numba-venv/lib/python3.11/site-packages")
N_ARMS, RATE_HZ, SECONDS, PREROLL = 8, 4000.0, 10.0, 32000
NODES, CHUNK = 432, 2**17 // 432          # the FSU coupling's polar nodes and samples per chunk
BLOCK = 1024                              # samples per block of the compiled structure path


def import_numba(site: str):
    try:
        import numba
    except ImportError:
        if os.path.isdir(site) and site not in sys.path:
            sys.path.append(site)
        try:
            import numba
        except ImportError:
            return None
    return numba


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        del out
    return float(np.median(times))


def ut_arm():
    """The UT arm of the shipped config (its plant, LOM and frame transform), as the integrated stage builds it."""
    import yaml

    from imod.config.cases import resolve_cases
    from imod.pipeline.integrated import structure_transforms

    schema = yaml.safe_load(open("workflow/schemas/config.schema.yaml"))
    cfg = yaml.safe_load(open("config/config.yaml"))
    cfg["cases"] = {"bench": {"array": {"arms": [{"station": "U1", "telescope": "UT"}]}}}
    case = resolve_cases(cfg, schema, root=".")["bench"]
    plants = {"UT": read_dataset("results/telescopes/UT/structure/plant_reduced.nc")}
    loms = {"UT": read_dataset("results/telescopes/UT/optics/lom.nc")}
    transforms = structure_transforms(loms, plants, {"UT": case["telescopes"]["UT"]})
    return build_arms(telescopes=[case["telescopes"]["UT"]], telescope_names=["UT"], stations=["U1"],
                      plants=plants, loms=loms, transforms=transforms, control=case["control"],
                      source=case["source"], atmosphere=case["atmosphere"])[0]


def complex_modes(Ad, Bd, C, D):
    """Per-sample multipliers μ (nz,), input rows as interleaved (Re, Im) columns (m, 2 nz) and [C D] acting on
    interleaved (Re ζ, Im ζ, u) (p, 2 nz + m) of the system's real modal form (ζ = x0 + i x1 per complex pair, a
    real mode as a complex scalar with zero imaginary part)."""
    Am, Bm, Cm = real_modal_form(Ad, Bd, C)
    n, m, p = Am.shape[0], Bm.shape[1], Cm.shape[0]
    pairs = [j for j in range(0, n - 1) if Am[j, j + 1] != 0.0 and (j == 0 or Am[j - 1, j] == 0.0)]
    real = sorted(set(range(n)) - {j for i in pairs for j in (i, i + 1)})
    nz = len(pairs) + len(real)
    mu = np.empty(nz, complex)
    bz = np.zeros((m, 2 * nz))
    cd = np.zeros((p, 2 * nz + m))
    for k, j in enumerate(pairs):
        mu[k] = Am[j, j] - 1j * Am[j, j + 1]
        bz[:, 2 * k], bz[:, 2 * k + 1] = Bm[j], Bm[j + 1]
        cd[:, 2 * k], cd[:, 2 * k + 1] = Cm[:, j], Cm[:, j + 1]
    for k, j in enumerate(real, start=len(pairs)):
        mu[k] = Am[j, j]
        bz[:, 2 * k] = Bm[j]
        cd[:, 2 * k] = Cm[:, j]
    cd[:, 2 * nz:] = D
    return mu, bz, cd


def compiled_structure(numba, mu, bz, cd):
    """The numba path (module docstring): ``run(u (batch, m, N), discard, threads)`` -> (batch, p, N - discard)."""
    @numba.njit(nogil=True, cache=False)
    def recursion(z, mu, e):
        # in place: e[k] (forced term b·u_k) becomes the state ζ_k; z the state at the block start, advanced
        for k in range(e.shape[0]):
            for j in range(mu.size):
                ek = e[k, j]
                e[k, j] = z[j]
                z[j] = mu[j] * z[j] + ek

    nz, m, p = mu.size, bz.shape[0], cd.shape[0]
    recursion(np.zeros(nz, complex), mu, np.zeros((2, nz), complex))           # compile before timing

    def run(u, discard, threads):
        nb, _, N = u.shape
        Y = np.empty((nb, p, N - discard))

        def arms(idx):
            W = np.empty((BLOCK, 2 * nz + m))                  # [Re ζ, Im ζ interleaved | u], time-major
            for b in idx:
                z = np.zeros(nz, complex)
                for t0 in range(0, N, BLOCK):
                    t1 = min(N, t0 + BLOCK)
                    w = W[:t1 - t0]
                    ub = u[b, :, t0:t1].T
                    np.matmul(ub, bz, out=w[:, :2 * nz])
                    recursion(z, mu, w[:, :2 * nz].view(complex))
                    if t1 > discard:
                        a = max(t0, discard)
                        w[:, 2 * nz:] = ub
                        np.matmul(cd, w[a - t0:].T, out=Y[b, :, a - discard:t1 - discard])
            return None

        groups = [list(range(i, nb, threads)) for i in range(threads)]
        if threads == 1:
            arms(groups[0])
        else:
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(arms, groups))
        return Y

    return run


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--numba-site", default=NUMBA_SITE)
    args = ap.parse_args()
    numba = import_numba(args.numba_site)
    if numba is None:
        print("numba is not importable: python3 -m venv /tmp/numba-venv && /tmp/numba-venv/bin/pip install "
              "numba==0.68.1 numpy==2.4.6 (or --numba-site); skipped")
        return
    print(f"numba {numba.__version__}, numpy {np.__version__}, {os.cpu_count()} cores, BLAS threads "
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'default')}, load average {os.getloadavg()[0]:.2f}")

    # 1. float32 cos, sin of one coupling chunk
    rng = np.random.default_rng(1)
    phi = (3.0 * rng.standard_normal((NODES, CHUNK))).astype(np.float32)
    c, s = np.empty_like(phi), np.empty_like(phi)

    @numba.njit(cache=False)
    def cos_sin(x, c, s):
        xf, cf, sf = x.ravel(), c.ravel(), s.ravel()
        for i in range(xf.size):
            cf[i] = np.cos(xf[i])
            sf[i] = np.sin(xf[i])

    cos_sin(phi, c, s)
    reps = 50

    def numpy_cs():
        for _ in range(reps):
            np.cos(phi, out=c)
            np.sin(phi, out=s)

    def numba_cs():
        for _ in range(reps):
            cos_sin(phi, c, s)

    t_np, t_nb = [], []
    for _ in range(args.repeat):
        t_np.append(median_time(numpy_cs, 1))
        t_nb.append(median_time(numba_cs, 1))
    n_el = 2 * phi.size * reps
    r_np, r_nb = n_el / np.median(t_np) / 1e9, n_el / np.median(t_nb) / 1e9
    print(f"coupling cos+sin, float32 ({NODES} x {CHUNK}): numpy {r_np:.2f} G/s, numba {r_nb:.2f} G/s "
          f"(numba / numpy = {r_nb / r_np:.2f})")

    # 2. structure, 8 arms
    arm = ut_arm()
    system = folded_structure_system(arm)
    system_inputs = [str(x) for x in arm.plant["inputs"]]
    sim = ModalSimulator(*system)
    run = compiled_structure(numba, *complex_modes(*system))
    n_t = int(SECONDS * RATE_HZ)
    # inputs of the plant's order of magnitude (wind forces ~400 N, ground accelerations ~1e-6 m s-2; the timing does
    # not depend on their values or spectra)
    scale = np.where(np.char.startswith(np.asarray(system_inputs, str), "wind_"), 400.0, 1e-6)
    u = rng.standard_normal((N_ARMS, sim.m, PREROLL + n_t)) * scale[:, None]
    ref = sim.simulate(u, discard=PREROLL, layout="state", threads=1)
    got = run(u, PREROLL, 2)
    diff = np.abs(got - ref).max() / np.abs(ref).max()
    del ref, got
    print(f"structure, {N_ARMS} arms x {n_t} samples after a {PREROLL}-sample preroll, {sim.n} states, "
          f"{sim.p} beam-state rows: compiled vs ModalSimulator, largest difference {diff:.2e} of the largest output")
    res = {(k, th): [] for k in ("lifted", "compiled") for th in (1, 2)}
    for _ in range(args.repeat):
        for th in (1, 2):
            res["lifted", th].append(median_time(
                lambda th=th: sim.simulate(u, discard=PREROLL, layout="state", threads=th), 1))
            res["compiled", th].append(median_time(lambda th=th: run(u, PREROLL, th), 1))
    for th in (1, 2):
        a, b = np.median(res["lifted", th]), np.median(res["compiled", th])
        print(f"  {th} thread{'s' if th > 1 else ' '}: ModalSimulator median {a:.3f} s, numba recursion + BLAS "
              f"median {b:.3f} s (compiled / ours = {b / a:.2f}; saves {1e3 * (a - b):.0f} ms)")


if __name__ == "__main__":
    main()
