"""Benchmark: the UT ray trace against a peer tracer (batoid), and the full UT linear optical model.

Prints, in one run on this machine:

1. the peer comparison (issue 17): the UT prescription (``data/optics/UT.yaml`` with the VCM curvature solved, all 18
   surfaces from M1 to the beam compressor: conics, flats, their vertex positions and orientations) exported to
   batoid (``batoid.Quadric`` / ``batoid.Paraboloid`` / ``batoid.Plane`` mirrors in a ``batoid.CompoundOptic``,
   each with the surface's own coordinate system), the same rays (the LOM's pupil grid, and a larger one for the
   rate) traced through both: rays per second of both on one core (batoid also on all cores), the chief-ray
   optical path and the exit-pupil OPD of both (and of an extended-precision trace, the arbiter), and Z7/Z8 (coma)
   after a 0.1 mm M2 decenter (45 deg between its local x and y), both fitted the same
   way (:mod:`imod.optics.analysis`: the rays to the nominal exit-pupil plane, OPD against the nominal chief ray,
   the LOM's Zernike projector);
2. the LOM (issue 4, target "in a few seconds", taken as <= 5 s on one core): 48 rigid-body perturbations, >= 1e4
   rays each, central differences with the h/2 convergence check (4 traces per perturbation), rays per second,
   rays x surfaces per second, the full ``lom`` stage time (with the linearity-range scan).

The peer is a benchmark-only install, not a dependency (``requirements-bench.txt``)::

    python3 -m venv /tmp/peer-venv && /tmp/peer-venv/bin/pip install -r requirements-bench.txt

The peer part runs in-process when batoid is importable, else through that venv's python (``--peer-python``,
default ``$IMOD_PEER_PYTHON`` or ``/tmp/peer-venv/bin/python``) in a subprocess; without either it is skipped with
this message.

    .venv/bin/python tests/benchmarks/bench_optics.py [--rays-across 116] [--rate-rays-across 512] [--skip-lom]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TARGET_S = 5.0
M2_DECENTER_M = 1e-4          # M2 decenter [m], at 45 deg between its local x and y (coma in both Z7 and Z8)
PEER_PYTHON = os.environ.get("IMOD_PEER_PYTHON", "/tmp/peer-venv/bin/python")
CREATE_PEER = "python3 -m venv /tmp/peer-venv && /tmp/peer-venv/bin/pip install -r requirements-bench.txt"


# ---------------------------------------------------------------------------------------------------------------
# the peer side (numpy + batoid only: this part also runs in the peer's venv, without imod)


def export_surfaces(surfaces) -> dict:
    """The sequential mirror list as plain arrays (shape, curvature, conic, vertex, local axes), for the peer."""
    bad = [s.name for s in surfaces if s.shape not in ("conic", "flat") or s.transmit]
    if bad:
        raise ValueError(f"surfaces {bad}: only conic and flat mirrors are exported to the peer")
    return {"name": np.array([s.name for s in surfaces]),
            "flat": np.array([s.shape == "flat" or s.curvature_1_per_m == 0.0 for s in surfaces]),
            "curvature": np.array([s.curvature_1_per_m for s in surfaces]),
            "conic": np.array([s.conic for s in surfaces]),
            "origin": np.array([s.origin_m for s in surfaces]),
            "rotation": np.array([s.rotation for s in surfaces])}


def batoid_optic(spec: dict):
    """batoid CompoundOptic of the exported mirrors: local frame = ours (columns of ``rotation`` = local axes in
    global coordinates, local +z towards the incident light), sag z = c r^2 / (1 + sqrt(1 - (1 + k) c^2 r^2)), so
    batoid's R = 1 / c; k = -1 exactly as ``batoid.Paraboloid`` (``batoid.Quadric(R, -1)`` returns NaN in 0.9.0)."""
    import batoid

    items = []
    for i, name in enumerate(spec["name"]):
        c, k = float(spec["curvature"][i]), float(spec["conic"][i])
        if spec["flat"][i]:
            surf = batoid.Plane()
        elif k == -1.0:
            surf = batoid.Paraboloid(1.0 / c)
        else:
            surf = batoid.Quadric(1.0 / c, k)
        items.append(batoid.Mirror(surf, name=f"{i:02d}_{name}",
                                   coordSys=batoid.CoordSys(origin=spec["origin"][i], rot=spec["rotation"][i])))
    return batoid.CompoundOptic(items, name="UT", coordSys=batoid.CoordSys())


def batoid_trace(optic, p0: np.ndarray, d0: np.ndarray, wavelength_m: float = 2.2e-6):
    """Trace through the optic; final positions [m], directions, path lengths [m] (global), failed/vignetted."""
    import batoid

    rv = batoid.RayVector(p0[:, 0].copy(), p0[:, 1].copy(), p0[:, 2].copy(), d0[:, 0].copy(), d0[:, 1].copy(),
                          d0[:, 2].copy(), t=0.0, wavelength=wavelength_m)
    out = optic.trace(rv).toCoordSys(batoid.CoordSys())
    return out.r, out.v, out.t, out.failed | out.vignetted


def peer_worker(inp: str, out: str) -> None:
    """The peer part from an ``.npz`` of surfaces and rays (``--peer-worker IN OUT``): results into ``OUT``."""
    d = np.load(inp)
    spec = {k[5:]: d[k] for k in d.files if k.startswith("spec_")}
    res = {}
    optic = batoid_optic(spec)
    for case in ("nominal", "decentered"):
        opt = optic if case == "nominal" else batoid_optic({k[4:]: d[k] for k in d.files if k.startswith("dec_")})
        r, v, t, bad = batoid_trace(opt, d["p0"], d["d0"])
        res.update({f"{case}_r": r, f"{case}_v": v, f"{case}_t": t, f"{case}_bad": bad})
    for g in range(int(d["n_grids"])):
        p, q = d[f"rate{g}_p0"], d[f"rate{g}_d0"]
        batoid_trace(optic, p, q)
        times = []
        for _ in range(int(d["repeat"])):
            t0 = time.perf_counter()
            batoid_trace(optic, p, q)
            times.append(time.perf_counter() - t0)
        res[f"rate{g}_times"] = np.array(times)
    np.savez(out, **res)


def run_peer(spec: dict, spec_dec: dict, p0, d0, grids: list, repeat: int, python: str, threads: int):
    """The peer results, in-process if batoid imports here, else via ``python``; None (and why) without it."""
    with tempfile.TemporaryDirectory() as tmp:
        inp, out = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        rays = {f"rate{g}_{k}": a for g, (p, q) in enumerate(grids) for k, a in (("p0", p), ("d0", q))}
        np.savez(inp, p0=p0, d0=d0, n_grids=len(grids), repeat=repeat, **rays,
                 **{f"spec_{k}": v for k, v in spec.items()}, **{f"dec_{k}": v for k, v in spec_dec.items()})
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS="1")
        try:
            import batoid  # noqa: F401

            cmd = [sys.executable, __file__, "--peer-worker", inp, out]
        except ImportError:
            if not os.path.exists(python):
                return None, (f"no peer: batoid is not importable here and {python} does not exist; create it "
                              f"with `{CREATE_PEER}` (or pass --peer-python)")
            cmd = [python, __file__, "--peer-worker", inp, out]
        # a subprocess either way: batoid's OpenMP thread count is fixed at its start
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if p.returncode != 0:
            return None, f"peer run failed ({' '.join(cmd[:2])}): {p.stderr.strip()[-800:]}"
        r = np.load(out)
        return {k: r[k] for k in r.files}, " ".join(cmd[:1])


# ---------------------------------------------------------------------------------------------------------------
# the comparison (imod side)


def wavefront(ref, projector, pos, dirs, opl):
    """OPD [m] at the nominal exit-pupil plane against the nominal chief ray, and the Noll coefficients [m]
    (:func:`imod.optics.analysis.beam_state`'s wavefront part, applied to either tracer's final rays)."""
    from imod.optics.raytrace import to_plane

    t_pl, _ = to_plane(pos, dirs, ref.plane_origin_m, ref.normal)
    opd = opl + t_pl - ref.chief_opl_m
    return opd, projector @ opd[1:]


def longdouble_trace(surfaces, p0: np.ndarray, d0: np.ndarray):
    """The arbiter: the same rays through the same surfaces in extended precision (numpy longdouble, 64-bit
    mantissa on x86) with imod's exact quadric intersection; final positions, directions, path lengths."""
    from imod.optics.raytrace import intersect

    ld = np.longdouble
    p, d = p0.T.astype(ld), d0.T.astype(ld)
    opl = np.zeros(p.shape[1], ld)
    for s in surfaces:
        t, x, nrm = intersect(s, p, d)
        d = d - 2 * (d * nrm).sum(axis=0) * nrm
        p, opl = x, opl + t
    return p.T, d.T, opl


def opd_longdouble(ref, pos, dirs, opl) -> np.ndarray:
    """OPD [m] to the nominal exit-pupil plane in longdouble (the arbiter's wavefront, any tracer's rays)."""
    ld = np.longdouble
    pos, dirs, nrm, org = (np.asarray(a, ld) for a in (pos, dirs, ref.normal, ref.plane_origin_m))
    return np.asarray(opl, ld) + ((org - pos) @ nrm) / (dirs @ nrm) - ld(ref.chief_opl_m)


def peer_comparison(train, args) -> None:
    from imod.optics.analysis import launch, nominal_reference, pupil_samples, zernike_projector
    from imod.optics.raytrace import trace

    surfaces = train.surfaces
    i2 = [s.name for s in surfaces].index("M2")
    dec = list(surfaces)
    h = M2_DECENTER_M / np.sqrt(2.0)
    dec[i2] = surfaces[i2].perturbed(np.array([h, h, 0, 0, 0, 0]))
    x, y = pupil_samples(train, args.rays_across)
    ref = nominal_reference(train, x, y)
    proj = zernike_projector(ref, x, y, 37)
    # ray 0 is the chief ray (pupil centre), then the LOM's pupil grid
    p0, d0 = launch(train, np.r_[0.0, x], np.r_[0.0, y])
    grids = [launch(train, *pupil_samples(train, k)) for k in (args.rays_across, args.rate_rays_across)]
    ours = {}
    for case, surfs in (("nominal", surfaces), ("decentered", dec)):
        tr = trace(surfs, p0, d0, file=train.file)
        ours[case] = (tr.position_m, tr.direction, tr.opl_m)
    rate_ours = []
    for rp, rd in grids:
        trace(surfaces, rp, rd)
        rate_ours.append(len(rp) / np.median([_time(lambda rp=rp, rd=rd: trace(surfaces, rp, rd))
                                              for _ in range(args.repeat)]))
    print(f"ray trace, UT M1..BC2 ({len(surfaces)} mirrors), median of {args.repeat}, one core: imod "
          + "; ".join(f"{r:,.0f} rays/s ({r * len(surfaces):,.0f} ray-surface/s) at {len(g[0])} rays ({k} across)"
                      for r, g, k in zip(rate_ours, grids, (args.rays_across, args.rate_rays_across), strict=True)))
    spec, spec_dec = export_surfaces(surfaces), export_surfaces(dec)
    peer = {}
    for threads in (1, os.cpu_count() or 1):
        res, how = run_peer(spec, spec_dec, p0, d0, grids, args.repeat, args.peer_python, threads)
        if res is None:
            print(f"  peer: skipped ({how})")
            return
        peer[threads] = res
        for g, (rp, _) in enumerate(grids):
            rate = len(rp) / np.median(res[f"rate{g}_times"])
            print(f"  batoid {rate:,.0f} rays/s at {len(rp)} rays with {threads} thread(s) (OMP_NUM_THREADS, {how}); "
                  f"imod / batoid = {rate_ours[g] / rate:.2f}; per ray and surface: imod "
                  f"{1e9 / (rate_ours[g] * len(surfaces)):.0f} ns, batoid {1e9 / (rate * len(surfaces)):.0f} ns")
    n_rate = len(grids[1][0])
    a = np.random.default_rng(0).standard_normal(n_rate)
    t_pass = min(_time(lambda: np.multiply(a, a)) for _ in range(args.repeat)) / n_rate
    print(f"  why: imod's trace is ~60 numpy passes over all rays per conic (~35 per flat) plus the kept per-surface "
          f"data; one elementwise pass costs {t_pass * 1e9:.1f} ns per ray here, batoid's fused C++ loop does a "
          "ray-surface in registers. Batoid-level speed needs a fused kernel per surface (numba/C++), or fewer, "
          "fused passes (numexpr)")
    res = peer[1]
    print(f"agreement on the LOM's pupil grid ({len(x)} rays + the chief ray), traced by both through the same "
          f"surfaces, OPD and Zernikes from both by the same code:")
    z = {}
    for case in ("nominal", "decentered"):
        pos, dirs, opl = ours[case]
        opd_o, z_o = wavefront(ref, proj, pos, dirs, opl)
        opd_p, z_p = wavefront(ref, proj, res[f"{case}_r"], res[f"{case}_v"], res[f"{case}_t"])
        z[case] = (z_o, z_p)
        print(f"  {case:10s}: chief-ray path imod {opl[0]:.9f} m, batoid {res[f'{case}_t'][0]:.9f} m (difference "
              f"{abs(opl[0] - res[f'{case}_t'][0]):.2e} m); chief-ray OPD imod {opd_o[0] * 1e9:+.4f} nm, batoid "
              f"{opd_p[0] * 1e9:+.4f} nm; pupil OPD difference rms {np.std(opd_o[1:] - opd_p[1:]) * 1e9:.2e} nm, "
              f"max {np.abs(opd_o - opd_p).max() * 1e9:.2e} nm; final positions max difference "
              f"{np.abs(pos - res[f'{case}_r']).max():.2e} m; failed/vignetted in batoid "
              f"{int(res[f'{case}_bad'].sum())}")
    # which one is right: the chief ray and 4 pupil rays again in extended precision
    pick = np.r_[0, 1 + np.linspace(0, len(x) - 1, 4).astype(int)]
    for case, surfs in (("nominal", surfaces), ("decentered", dec)):
        pos, dirs, opl = longdouble_trace(surfs, p0[pick], d0[pick])
        arb = opd_longdouble(ref, pos, dirs, opl)
        o = ours[case]
        e_o = np.abs(opd_longdouble(ref, o[0][pick], o[1][pick], o[2][pick]) - arb).max()
        e_p = np.abs(opd_longdouble(ref, res[f"{case}_r"][pick], res[f"{case}_v"][pick], res[f"{case}_t"][pick])
                     - arb).max()
        print(f"  {case:10s}: OPD against an extended-precision (longdouble) trace of the chief ray and 4 pupil rays: "
              f"imod {float(e_o) * 1e9:.2e} nm, batoid {float(e_p) * 1e9:.2e} nm")
    for j in (7, 8):
        do = z["decentered"][0][j - 1] - z["nominal"][0][j - 1]
        dp = z["decentered"][1][j - 1] - z["nominal"][1][j - 1]
        print(f"  Z{j} after a {M2_DECENTER_M * 1e3:.1f} mm M2 decenter: imod {do * 1e9:+.4f} nm, batoid "
              f"{dp * 1e9:+.4f} nm (difference {abs(do - dp) * 1e9:.2e} nm, {abs(do - dp) / max(abs(dp), 1e-30):.1e} "
              "relative)")


def _time(f) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------------------------
# the LOM (issue 4)


def lom_benchmark(train, args) -> None:
    from imod.optics.lom import sensitivity_matrix

    kw = dict(rays_across=args.rays_across, zernike_terms=37, translation_step_m=1e-6, rotation_step_rad=1e-7)
    sensitivity_matrix(train, **{**kw, "rays_across": 16}, linearity=False)  # warm-up
    t0 = time.perf_counter()
    r = sensitivity_matrix(train, **kw, linearity=False)
    dt = time.perf_counter() - t0
    n_pert = len(r["perturbation_labels"])
    n_rays = r["n_rays"] * n_pert * 4
    n_surf = len(train.surfaces)
    print(f"UT LOM: {n_pert} perturbations x {r['n_rays']} rays x 4 traces ({n_surf} surfaces): {dt:.2f} s")
    print(f"  {n_rays / dt:,.0f} rays/s, {n_rays * n_surf / dt:,.0f} ray-surface intersections/s")
    print(f"  max step convergence |S(h)-S(h/2)|/|S(h)| = {r['convergence'].max():.2e}")
    print(f"  ratio to the {TARGET_S:.0f} s target: {dt / TARGET_S:.2f}")
    t0 = time.perf_counter()
    sensitivity_matrix(train, **kw, linearity=True, linearity_tolerance=0.1)
    print(f"full lom stage computation (with linearity-range scan): {time.perf_counter() - t0:.2f} s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rays-across", type=int, default=116)
    ap.add_argument("--rate-rays-across", type=int, default=512, help="second, larger pupil grid of the rays/s "
                    "comparison (the first is --rays-across, the LOM's)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--peer-python", default=PEER_PYTHON)
    ap.add_argument("--skip-lom", action="store_true")
    ap.add_argument("--peer-worker", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.peer_worker:
        peer_worker(*args.peer_worker)
        return
    from imod.optics.analysis import adjust_curvature
    from imod.optics.prescription import load_train

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    train, _ = adjust_curvature(load_train(ROOT / "data/optics/UT.yaml"))
    peer_comparison(train, args)
    if not args.skip_lom:
        lom_benchmark(train, args)


if __name__ == "__main__":
    main()
