"""Issues 6 and 17 benchmark: eight UT arms (the reduced structure plant of ``plant_reduced.nc``: N = 37 states at
issue 6, 116 with the fidelity issue's model) for 10 s at 4 kHz through the integrated model.

Prints, in one run on this machine:

1. the project's integrated closed loop (:func:`imod.pipeline.integrated.integrated_closed_loop_stage` with
   ``threads=2``, the machine's 2 cores: structure, frames, LOM, vibration lines, tip/tilt loops, lateral pupil, the
   FSU's full-wavefront single-mode coupling per sensor sample on the configured quadrature, fringe tracking) in the
   default multi-rate configuration (tip/tilt and FSU at 1 kHz): wall time and real-time factor, best and
   **median** of ``--repeat`` runs (target >= 50x as a median), and the same on one thread;
2. the same model through the reference path (issue 17: ``imod.integrated.closed_loop.FAST_PATH = False`` and
   ``threads=1``: the per-sample vibration lines of ``imod.structure.vibration``, serial coupling and structure
   outputs): its wall times, and the largest difference of every output variable of ``closed_loop.nc`` from it,
   relative to that variable's largest magnitude (target <= 1e-9);
3. the work floor of the model as configured, at this machine's rates measured in the same run just before each
   timed run (:func:`measured_rates`: DGEMM 1500^3 on one core, SGEMM of the coupling's own shape, numpy's float32
   cos/sin, float64 cos/sin and normal draws): the GEMM-type FLOPs (dense reduced plant + folded LOM per arm
   and step, issue 6's count without the preroll; loops; the vibration lines' block GEMMs and S x into the beam
   state; the coupling's OPD map per FSU sample and node) at the DGEMM / SGEMM rates, plus the transcendentals
   (cos, sin per coupling node and FSU sample; cos, sin per vibration line and 16-sample block) and the normal
   draws of the vibration lines' envelope nodes at their measured rates (:func:`work_counts`). Elementwise passes
   and memory traffic are not counted. The ratio is the median over the runs of wall time / (floor / 2), each run
   against its own floor (target <= 3); a tighter floor with the structure counted in modal form is printed too;
4. the single-rate model against python-control ``interconnect`` + ``forced_response`` of the identical discrete
   closed loop: wall times, ratio (target >= 20x) and the maximum relative difference of the outputs.

Needs ``results/telescopes/UT/structure/plant_reduced.nc`` and ``results/telescopes/UT/optics/lom.nc``
(``snakemake --cores 2 results/telescopes/UT/structure/plant_reduced.nc results/telescopes/UT/optics/lom.nc``).

    .venv/bin/python tests/benchmarks/bench_integrated.py [--seconds 10] [--arms 8] [--repeat 5] [--skip-peer]
        [--profile]
"""

from __future__ import annotations

import argparse
import copy
import os
import time

import control as ct
import numpy as np
import xarray as xr
import yaml
from scipy.signal import lfilter

from imod.config.cases import resolve_cases
from imod.control.controller import Controller, FringeTracker, loop_transfer_functions
from imod.control.delay_line import DelayLine
from imod.control.fringe_sensor import FringeSensorConfig
from imod.integrated.loops import loop_models
from imod.io.netcdf import read_dataset
from imod.pipeline.integrated import build_arms, integrated_closed_loop_stage, structure_transforms

STATIONS = ["U1", "U2", "U3", "U4", "A0", "B2", "C1", "D0"]


def config(n_arms: int) -> dict:
    schema = yaml.safe_load(open("workflow/schemas/config.schema.yaml"))
    cfg = yaml.safe_load(open("config/config.yaml"))
    # the arms at AT stations carry a UT too; their vibration lines (telescope_id 'station' needs U1..U4) are UT1's,
    # through a second type "UTb" identical to "UT" otherwise (same plant, LOM and transform)
    cfg["telescopes"]["UTb"] = copy.deepcopy(cfg["telescopes"]["UT"])
    cfg["telescopes"]["UTb"].setdefault("vibration", {})["telescope_id"] = "UT1"
    arms = [{"station": s, "telescope": "UT" if s.startswith("U") else "UTb"} for s in STATIONS[:n_arms]]
    cfg["cases"] = {"bench": {"array": {"arms": arms}}}
    return resolve_cases(cfg, schema, root=".")["bench"]


def disturbances(cfg: dict, n_arms: int, n_t: int, fs: float, seed: int = 1) -> xr.Dataset:
    """Inputs of realistic size and spectra: wind forces and ground acceleration from the project's models
    (imod.structure.loads: von Karman wind per load case, Peterson NHNM), first-order low-passed
    atmospheric terms (timing does not depend on their spectra; the FT residual stays inside +-lambda/2 so that
    the single-rate comparison is linear)."""
    from imod.structure.loads import disturbance_series

    rng = np.random.default_rng(seed)

    def red(shape, corner_hz, rms):
        # second-order low-pass (two first-order poles): a smooth, atmosphere-like series starting at 0
        a = np.exp(-2 * np.pi * corner_hz / fs)
        x = lfilter([(1 - a) ** 2], [1, -2 * a, a * a], rng.standard_normal(shape), axis=-1)
        x -= x[..., :1]
        return x * rms / max(x.std(), 1e-300)

    lc = cfg["telescopes"]["UT"]["structure"]["wind_load_cases"]
    n_pre = int(8 * fs)                       # preroll: the structure enters t = 0 in its stationary response
    n_fft = 1 << int(np.ceil(np.log2(n_t + n_pre)))
    order = np.r_[np.arange(n_fft - n_pre, n_fft), np.arange(n_t)]
    wind = np.empty((n_arms, len(lc), n_pre + n_t))
    ground = np.empty((n_arms, 3, n_pre + n_t))
    for a in range(n_arms):
        ser = disturbance_series(dict(cfg["wind"], seed=cfg["wind"]["seed"] + 1000 * a),
                                 dict(cfg["seismic"], seed=cfg["seismic"]["seed"] + 1000 * a), lc,
                                 sample_rate_hz=fs, n_samples=n_fft)
        wind[a] = [ser[f"wind_{k}"][order] for k in lc]
        ground[a] = [ser[f"ground_a{x}"][order] for x in "xyz"]
    noll = np.arange(4, 38)
    return xr.Dataset(
        {"piston_opd": (("arm", "time"), red((n_arms, n_t), 1.0, 1e-6)),
         "tilt": (("arm", "axis", "time"), red((n_arms, 2, n_t), 2.0, 2e-7)),
         "zernike_opd": (("arm", "noll", "time"), red((n_arms, noll.size, n_t), 2.0, 5e-8)),
         "structure_wind_force": (("arm", "load_case", "time"), wind[..., n_pre:]),
         "structure_ground_acceleration": (("arm", "axis3", "time"), ground[..., n_pre:]),
         "structure_wind_force_preroll": (("arm", "load_case", "preroll"), wind[..., :n_pre]),
         "structure_ground_acceleration_preroll": (("arm", "axis3", "preroll"), ground[..., :n_pre])},
        coords={"time": np.arange(n_t) / fs, "noll": noll, "load_case": list(lc)})


#: worker threads of the timed runs (``integrated_closed_loop_stage(threads=...)``): the machine's 2 cores
THREADS = 2


def run_ours(cfg, dist, plants, loms, transforms, *, noise=True, threads=THREADS):
    arms = cfg["array"]["arms"]
    tels = [cfg["telescopes"][a["telescope"]] for a in arms]
    t0 = time.perf_counter()
    ds = integrated_closed_loop_stage(
        dist, plants=plants, loms=loms, control=cfg["control"], source=cfg["source"], atmosphere=cfg["atmosphere"],
        telescopes=tels, telescope_names=[a["telescope"] for a in arms], stations=[a["station"] for a in arms],
        transforms=transforms, fringe_sensor_noise=noise, threads=threads)
    return ds, time.perf_counter() - t0


def peer_system(arm_models, cfg) -> ct.StateSpace:
    """The single-rate closed loop as one python-control interconnection of discrete systems."""
    c = cfg["control"]
    dt = 1.0 / c["simulation_rate_hz"]
    n_arm = len(arm_models)
    ref = c["reference_arm"]
    labels = arm_models[0].state_labels
    nz = len(labels)
    iz1 = labels.index("Z1")
    syss, ins, outs = [], [], []
    ft = loop_transfer_functions(FringeTracker(
        sensor=FringeSensorConfig.from_config(c["fringe_sensor"]).sensor(np.inf),
        controller=Controller.from_config(c["controller"]), delay_line=DelayLine.from_config(c["delay_line"]),
        simulation_rate_hz=c["simulation_rate_hz"], fringe_tracking=True, reference_arm=ref, acquisition=True))
    for i, arm in enumerate(arm_models):
        p = arm.plant
        rows = [list(p["outputs"]).index(o) for o in arm.mirror_outputs]
        st = arm.lom @ arm.to_lom
        u_names = [f"u{i}_{k}" for k in range(len(p["inputs"]))]
        a_names = [f"a{i}_{k}" for k in range(nz)]
        syss.append(ct.ss(p["Ad"], p["Bd"], st @ p["C"][rows], st @ p["D"][rows], dt, inputs=u_names,
                          outputs=[f"zs{i}_{k}" for k in range(nz)], name=f"structure{i}"))
        mods = loop_models(arm.tiptilt)
        P, K = mods["P"], mods["K"]
        for ax in range(2):
            syss.append(ct.ss(P.A, P.B, P.C, P.D, dt, inputs=[f"tu{i}_{ax}"], outputs=[f"ty{i}_{ax}"],
                              name=f"tt_act{i}_{ax}"))
            syss.append(ct.ss(K.A, K.B, -K.C, -K.D, dt, inputs=[f"zc{i}_{arm.image_rows[ax]}"],
                              outputs=[f"tu{i}_{ax}"], name=f"tt_ctl{i}_{ax}"))
        cols = list(arm.tiptilt_columns)
        E = arm.lom[:, cols] @ np.linalg.inv(arm.lom[np.ix_(list(arm.image_rows), cols)])
        Dz = np.hstack([np.eye(nz), np.eye(nz), E])
        syss.append(ct.ss(np.zeros((0, 0)), np.zeros((0, 2 * nz + 2)), np.zeros((nz, 0)), Dz, dt,
                          inputs=[f"zs{i}_{k}" for k in range(nz)] + a_names + [f"ty{i}_0", f"ty{i}_1"],
                          outputs=[f"zc{i}_{k}" for k in range(nz)], name=f"optics{i}"))
        ins += u_names + a_names
        outs += [f"zc{i}_{k}" for k in range(nz)]
        # delay line of arm i (reference: none) and the path
        if i != ref:
            G, C, Dl = ft["plant"], ft["controller"], ft["delay"]
            syss.append(ct.ss(G.A, G.B, G.C, G.D, dt, inputs=[f"dc{i}"], outputs=[f"d{i}"], name=f"dl{i}"))
            ctl = ct.series(Dl, C)
            syss.append(ct.ss(ctl.A, ctl.B, -ctl.C, -ctl.D, dt, inputs=[f"opd{i}"], outputs=[f"dc{i}"],
                              name=f"opdc{i}"))
            syss.append(ct.ss(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)),
                              np.array([[1.0, 1.0, 0.0], [1.0, 1.0, -1.0]]), dt,
                              inputs=[f"zc{i}_{iz1}", f"d{i}", f"path{ref}"], outputs=[f"path{i}", f"opd{i}"],
                              name=f"fsu{i}"))
        else:
            syss.append(ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], dt,
                              inputs=[f"zc{i}_{iz1}"], outputs=[f"path{i}"], name=f"path_ref{i}"))
    outs += [f"path{i}" for i in range(n_arm)]
    return ct.interconnect(syss, inplist=ins, outlist=outs, inputs=ins, outputs=outs, dt=dt)


def peer_inputs(arm_models, dist) -> np.ndarray:
    from imod.integrated.model import atmosphere_beam_state

    rows = []
    for i, arm in enumerate(arm_models):
        cases = [str(c) for c in dist["load_case"].values]
        for name in arm.plant["inputs"]:
            if name.startswith("wind_"):
                rows.append(dist["structure_wind_force"].values[i, cases.index(name[5:])])
            else:
                rows.append(dist["structure_ground_acceleration"].values[i, "xyz".index(name[-1])])
        a = atmosphere_beam_state(arm, piston_m=dist["piston_opd"].values[i], tilt_rad=dist["tilt"].values[i],
                                  zernike_m=dist["zernike_opd"].values[i],
                                  zernike_noll=[int(j) for j in dist["noll"].values])
        rows.extend(a)
    return np.asarray(rows)


def dgemm_rate(n: int = 2000, reps: int = 3) -> float:
    a = np.random.default_rng(0).standard_normal((n, n))
    b = a.copy()
    a @ b
    t = min(_time(lambda: a @ b) for _ in range(reps))
    return 2 * n**3 / t


def dgemm_rate_one_core() -> float:
    """DGEMM rate of one core (a subprocess with OPENBLAS_NUM_THREADS=1)."""
    import subprocess
    import sys

    code = ("import sys; sys.path.insert(0, 'tests/benchmarks'); import bench_integrated as b; "
            "print(b.dgemm_rate())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1"))
    return float(out.stdout.strip().splitlines()[-1])


def _time(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


class reference_path:
    """Context: the unoptimised path of issue 17 (reference vibration lines; run it with ``threads=1``: serial
    coupling and structure outputs)."""

    def __enter__(self):
        import imod.integrated.closed_loop as cl

        self.saved = cl.FAST_PATH
        cl.FAST_PATH = False
        return self

    def __exit__(self, *exc):
        import imod.integrated.closed_loop as cl

        cl.FAST_PATH = self.saved


def max_differences(ds: xr.Dataset, ref: xr.Dataset) -> tuple[float, str, float]:
    """Largest |ds - ref| / max |ref| over the numeric data variables, its variable, and the largest absolute one."""
    worst, name, worst_abs = 0.0, "", 0.0
    for k in ref.data_vars:
        if not np.issubdtype(ref[k].dtype, np.number):
            continue
        a, b = np.asarray(ds[k].values, float), np.asarray(ref[k].values, float)
        d = np.abs(a - b).max(initial=0.0)
        rel = d / max(np.abs(b).max(initial=0.0), 1e-300)
        worst_abs = max(worst_abs, d)
        if rel > worst:
            worst, name = rel, k
    return worst, name, worst_abs


def work_counts(cfg: dict, plants: dict, loms: dict, transforms: dict, n_arms: int, n_t: int, n_pre: int) -> dict:
    """The model's necessary work in one run, by kind: GEMM-type FLOPs (float64 and the coupling's float32),
    transcendentals (float32 coupling, float64 vibration lines) and Gaussian draws.

    The counts follow the model as configured: the FSU coupling on its quadrature's nodes
    (``control.fringe_sensor.coupling_quadrature``: the 12 x 36 polar nodes, or the grid's pupil pixels), per FSU
    sample the OPD map (a GEMM over the Z2.. modes), cos and sin per node and the overlap (with the shift series);
    the vibration lines with their envelope nodes (:func:`imod.structure.vibration.envelope_step`: 2 normal draws
    per node, one cos and sin per line and block of ``ENVELOPE_MAX_STEP`` samples, the block GEMM of
    :func:`imod.integrated.closed_loop.line_displacements`; lines with frequency wander per sample)."""
    from imod.control.injection import POLAR_NODES, fsu_pupil_field
    from imod.pipeline.integrated import arm_vibrations
    from imod.structure.vibration import ENVELOPE_MAX_STEP, envelope_step

    tel = cfg["telescopes"]["UT"]
    p = plants["UT"]
    n, m = p.sizes["state"], p.sizes["input"]
    labels = build_arms(telescopes=[tel], telescope_names=["UT"], stations=STATIONS[:1], plants=plants, loms=loms,
                        transforms=transforms, control=cfg["control"], source=cfg["source"],
                        atmosphere=cfg["atmosphere"])[0].state_labels
    q = len(labels)
    # structure (dense floor, issue 6's count: A x + B u and the folded outputs per run step; the structure preroll
    # is left out, which makes the floor lower) and loops
    f64 = n_arms * (2 * n * n + 2 * n * m + 2 * q * (n + m) + 2 * q * 2 + 40) * n_t
    # the tighter count of the same work with the structure in modal form (imod.structure.simulate): 2x2 rotation
    # blocks (8 flop per pair), B u, the folded outputs C x + D u
    f64_modal = n_arms * (4 * n + 2 * n * m + 2 * q * (n + m) + 2 * q * 2 + 40) * n_t
    arms = cfg["array"]["arms"]
    vib = arm_vibrations([cfg["telescopes"][a["telescope"]] for a in arms], [a["station"] for a in arms],
                         has_lom=[True] * n_arms)
    fs_sim = cfg["control"]["simulation_rate_hz"]
    all_lines = [ln for v in vib if v is not None for ln in v.lines]
    mirrors = sum(len(v.mirrors) for v in vib if v is not None)
    f64 += 2 * q * mirrors * n_t                                 # S[:, tz] x(t) into the beam state
    f64_modal += 2 * q * mirrors * n_t
    n_blocks = -(-n_t // ENVELOPE_MAX_STEP)
    t64 = normals = 0
    for ln in all_lines:
        d = envelope_step(ln.width_hz, fs_sim)
        normals += 2 * (-(-(n_t - 1) // d) + 1)
        if ln.drift_hz > 0:
            t64 += 2 * n_t
            normals += n_t + 1
        else:
            t64 += 2 * n_blocks
            k = ENVELOPE_MAX_STEP // d + 1                       # the block GEMM: 2 K real columns x B samples
            f64 += 4 * k * n_t
            f64_modal += 4 * k * n_t
    fs = cfg["control"]["fringe_sensor"]
    n_s = -(-n_t // int(round(fs_sim / fs["sample_rate_hz"])))
    sensor = FringeSensorConfig.from_config(fs)
    if sensor.coupling_quadrature == "polar":
        n_pix = POLAR_NODES[0] * POLAR_NODES[1]
    else:
        field, _ = fsu_pupil_field(1.0, tel["central_obscuration_ratio"], sensor.coupling_grid_points)
        n_pix = int(np.count_nonzero(field))
    k_modes = sum(1 for s in labels if s.startswith("Z") and s[1:].isdigit() and int(s[1:]) >= 2)  # Z2.. rows
    # per FSU sample and node: the phase map (GEMM over the modes), cos and sin, and the overlap as two GEMMs with
    # the 6 weight rows of the shift's series (imod.vinci.fiber._coupling_chunk_phase; the benchmark's shifts are
    # within SHIFT_SERIES_MAX, so no exp per node)
    f32 = n_arms * n_s * (2 * n_pix * k_modes + 2 * 2 * 6 * n_pix)
    return {"f64": f64, "f64_modal": f64_modal, "f32": f32, "n_pix": n_pix, "k_modes": k_modes, "n_s": n_s,
            "lines": len(all_lines), "quadrature": sensor.coupling_quadrature,
            "t32": 2 * n_pix * n_s * n_arms,                    # cos, sin per node and FSU sample
            "t64": t64, "normals": normals, "n": n, "m": m, "q": q}


def measured_rates(w: dict, reps: int = 5) -> dict:
    """This machine's rates for each kind of work, one core, measured now (best of ``reps``)."""
    rng = np.random.default_rng(0)
    big = rng.standard_normal((1500, 1500))
    if os.environ.get("OPENBLAS_NUM_THREADS") == "1":
        out = {"dgemm": 2 * 1500**3 / min(_time(lambda: big @ big) for _ in range(reps))}
    else:
        out = {"dgemm": dgemm_rate_one_core()}
    chunk = max(1, 2**17 // w["n_pix"])
    b = rng.standard_normal((w["n_pix"], w["k_modes"])).astype(np.float32)
    c = rng.standard_normal((w["k_modes"], chunk)).astype(np.float32)
    o = np.empty((w["n_pix"], chunk), np.float32)
    per = 50
    out["sgemm_shape"] = 2 * b.size * chunk * per / min(
        _time(lambda: [np.matmul(b, c, out=o) for _ in range(per)]) for _ in range(reps))
    x = (rng.standard_normal(o.shape) * 0.5).astype(np.float32)          # phases of order 1 rad (the model's)
    t32 = min(_time(lambda: (np.cos(x, out=o), np.sin(x, out=o))) for _ in range(reps))
    out["t32"] = 2 * x.size / t32
    ph = np.cumsum(np.full(40000, 2 * np.pi * 50 / 4000.0))
    o64 = np.empty_like(ph)
    out["t64"] = 2 * ph.size / min(_time(lambda: (np.cos(ph, out=o64), np.sin(ph, out=o64))) for _ in range(reps))
    out["normals"] = ph.size / min(_time(lambda: rng.standard_normal(out=o64)) for _ in range(reps))
    return out


def floor_seconds(w: dict, r: dict, modal: bool = False) -> float:
    """One-core floor [s]: each kind of work at its measured rate (elementwise passes not counted); ``modal``: the
    structure counted in its modal form (the tighter floor) instead of issue 6's dense 2 N^2."""
    return (w["f64_modal" if modal else "f64"] / r["dgemm"] + w["f32"] / r["sgemm_shape"] + w["t32"] / r["t32"]
            + w["t64"] / r["t64"] + w["normals"] / r["normals"])


def profile_stages(cfg, dist, plants, loms, transforms, label: str, threads: int = THREADS) -> None:
    """Where the time goes: cumulative seconds of the model's stages (cProfile of the calling thread: wall time of
    each stage, worker threads included; ~10% slower than the timing)."""
    import cProfile
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    run_ours(cfg, dist, plants, loms, transforms, threads=threads)
    pr.disable()
    st = pstats.Stats(pr).stats
    stages = [("FSU coupling (fsu_coupling_from_beam_state)", "fsu_coupling_from_beam_state"),
              ("  of which the overlap (fiber._coupling_nodes)", "_coupling_nodes"),
              ("  of which the period means (period_mean)", "period_mean"),
              ("vibration lines (_vibration_and_sensing)", "_vibration_and_sensing"),
              ("vibration tables (arm_vibrations: CSV)", "arm_vibrations"),
              ("structure (structure_beam_state)", "structure_beam_state"),
              ("tip/tilt + pupil loops (simulate_arm_loops)", "simulate_arm_loops"),
              ("fringe tracking (simulate_fringe_tracking)", "simulate_fringe_tracking"),
              ("closed_loop.nc variables (integrated_dataset)", "integrated_dataset"),
              ("total (integrated_closed_loop_stage)", "integrated_closed_loop_stage")]
    print(f"profile, {label}:")
    for text, fn in stages:
        t = sum(v[3] for k, v in st.items() if k[2] == fn)
        print(f"  {text:52s} {t:7.3f} s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--arms", type=int, default=8)
    ap.add_argument("--skip-peer", action="store_true")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of ours (best and median are printed)")
    ap.add_argument("--reference-repeat", type=int, default=5, help="timed runs of the reference path, each right "
                    "after a fast run")
    ap.add_argument("--profile", action="store_true", help="print where the time goes, reference and fast path")
    args = ap.parse_args()
    cfg = config(args.arms)
    fs = cfg["control"]["simulation_rate_hz"]
    n_t = int(round(args.seconds * fs))
    plant = read_dataset("results/telescopes/UT/structure/plant_reduced.nc")
    lom = read_dataset("results/telescopes/UT/optics/lom.nc")
    plants, loms = {"UT": plant, "UTb": plant}, {"UT": lom, "UTb": lom}
    transforms = structure_transforms(loms, plants, {t: cfg["telescopes"][t] for t in ("UT", "UTb")})
    dist = disturbances(cfg, args.arms, n_t, fs)
    n_pre = dist.sizes["preroll"]
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(f"{args.arms} UT arms, {args.seconds} s at {fs:.0f} Hz ({n_t} steps, preroll {n_pre}), reduced plant N = "
          f"{plant.sizes['state']} states, BLAS threads {threads}, model threads {THREADS}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    w = work_counts(cfg, plants, loms, transforms, args.arms, n_t, n_pre)

    # reference path: its outputs (its wall times are taken below, interleaved with the fast runs)
    with reference_path():
        ref = run_ours(cfg, dist, plants, loms, transforms, threads=1)[0]
    if args.profile:
        with reference_path():
            profile_stages(cfg, dist, plants, loms, transforms, "reference path (threads=1)", threads=1)
        profile_stages(cfg, dist, plants, loms, transforms, "fast path, threads=1", threads=1)
        profile_stages(cfg, dist, plants, loms, transforms, f"fast path, threads={THREADS}")

    # Each timed run is paired with a measurement of the machine's rates just before it (the machine's speed
    # drifts, other users), so every run has its own floor; best and median of the ratios are printed. A run's
    # result is released before the next run (the outputs are deterministic: the last one is kept): holding results
    # makes every run write ~150 MB of memory the process has not used, and on this virtual machine the first write
    # to guest memory that is not backed by the host costs ~10x a normal write, which times the hypervisor.
    times, ratios, rates = [], [], []
    ds = run_ours(cfg, dist, plants, loms, transforms)[0]          # warm-up (imports, caches)
    # Each fast run is followed by a reference run (--reference-repeat of them): the pair sees the same load, and
    # the median of the per-pair ratios is the speed-up.
    t_ref, pair = [], []
    for k in range(args.repeat):
        del ds
        rates.append(measured_rates(w))
        ds, t = run_ours(cfg, dist, plants, loms, transforms)
        times.append(t)
        ratios.append(t / (floor_seconds(w, rates[-1]) / 2))
        if k < args.reference_repeat:
            with reference_path():
                t_ref.append(run_ours(cfg, dist, plants, loms, transforms, threads=1)[1])
            pair.append(t / t_ref[-1])
    t_multi, t_med = min(times), float(np.median(times))
    rel, name, dabs = max_differences(ds, ref)
    print(f"ours, multi-rate (TT/FSU 1 kHz): median {t_med:.3f} s, best {t_multi:.3f} s of {args.repeat} "
          f"(all: {' '.join(f'{t:.3f}' for t in times)}); real-time factor median {args.seconds / t_med:.1f}, "
          f"best {args.seconds / t_multi:.1f} (target >= 50 median); FT residual rms "
          f"{ds['residual_opd_rms'].values.max() * 1e9:.1f} nm")
    print(f"reference path: median {np.median(t_ref):.3f} s of {len(t_ref)} (real-time factor "
          f"{args.seconds / np.median(t_ref):.1f}); fast / reference, median of the {len(pair)} interleaved pairs = "
          f"{np.median(pair):.2f} (all: {' '.join(f'{x:.2f}' for x in pair)})")
    t_one = [run_ours(cfg, dist, plants, loms, transforms, threads=1)[1] for _ in range(args.reference_repeat)]
    print(f"fast path on one thread (threads=1): median {np.median(t_one):.3f} s of {len(t_one)}; one thread / "
          f"reference (also threads=1) = {np.median(t_one) / np.median(t_ref):.2f}; 2 threads / 1 thread = "
          f"{t_med / np.median(t_one):.2f}")
    print(f"  outputs vs reference: largest difference {rel:.2e} of the variable's largest magnitude ({name}); "
          f"largest absolute {dabs:.2e} in the variable's units (target <= 1e-9 relative)")
    r = {k: float(np.median([x[k] for x in rates])) for k in rates[0]}
    f1 = floor_seconds(w, r)
    print(f"work: {w['f64']:.3e} flop float64 (structure {w['n']} states x {w['m']} inputs {w['q']} "
          f"beam states, loops, {w['lines']} vibration lines), {w['f32']:.3e} flop float32 (coupling, "
          f"{w['quadrature']} quadrature: {w['n_pix']} nodes x {w['k_modes']} modes x {w['n_s']} FSU samples x "
          f"{args.arms} arms), {w['t32']:.3e} float32 cos/sin, {w['t64']:.3e} float64 cos/sin, "
          f"{w['normals']:.3e} normal draws")
    print(f"rates (one core, median of the per-run measurements): DGEMM {r['dgemm'] / 1e9:.1f} GFLOP/s (1500^3), "
          f"SGEMM of the coupling shape {r['sgemm_shape'] / 1e9:.1f} GFLOP/s, float32 cos/sin "
          f"{r['t32'] / 1e9:.2f} G/s, float64 cos/sin {r['t64'] / 1e9:.3f} G/s, normals {r['normals'] / 1e9:.3f} G/s")
    parts = {"float64 GEMM": w["f64"] / r["dgemm"], "coupling SGEMM": w["f32"] / r["sgemm_shape"],
             "coupling cos/sin": w["t32"] / r["t32"], "line cos/sin": w["t64"] / r["t64"],
             "line draws": w["normals"] / r["normals"]}
    print("floor parts (one core): " + ", ".join(f"{k} {v:.3f} s" for k, v in parts.items()))
    print(f"floor: {f1:.3f} s on one core, {f1 / 2:.3f} s on 2 cores (real-time factor at the floor "
          f"{2 * args.seconds / f1:.1f}); ours / 2-core floor per run: median {np.median(ratios):.2f}, best "
          f"{min(ratios):.2f} (target <= 3; all: {' '.join(f'{x:.2f}' for x in ratios)}); ours / one-core floor "
          f"median {t_med / f1:.2f}")
    fm = floor_seconds(w, r, modal=True)
    print(f"tighter floor, the structure in modal form ({w['f64_modal']:.3e} flop float64): {fm:.3f} s on one core, "
          f"{fm / 2:.3f} s on 2 cores (real-time factor at that floor {2 * args.seconds / fm:.1f}); ours / it: median "
          f"{t_med / (fm / 2):.2f}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")

    del ds
    single_rate_and_peer(args, cfg, dist, plants, loms, transforms, floor_1core=f1)


def single_rate_and_peer(args, cfg: dict, dist: xr.Dataset, plants: dict, loms: dict, transforms: dict, *,
                         floor_1core: float) -> None:
    """Part 4 of the module docstring: the single-rate model, and python-control on the same closed loop."""
    fs = cfg["control"]["simulation_rate_hz"]
    n_t = dist.sizes["time"]
    f1 = floor_1core
    single = copy.deepcopy(cfg)
    c = single["control"]
    # same loop bandwidths at 4x the rate: integrator gains per sample / 4 (tip/tilt and the OPD PI's integral)
    c["tiptilt"].update(sensor_rate_hz=fs, noise=False,
                        gain=cfg["control"]["tiptilt"]["gain"] * cfg["control"]["tiptilt"]["sensor_rate_hz"] / fs)
    c["fringe_sensor"]["sample_rate_hz"] = fs
    c["controller"]["integral_gain"] = cfg["control"]["controller"]["integral_gain"] * 1000.0 / fs
    c["acquisition"] = False
    # the python-control model is the plant + loops: no exogenous vibration lines, the FSU at full-aperture flux
    for tel in single["telescopes"].values():
        if "vibration" in tel:
            tel["vibration"]["enabled"] = False
    c["fringe_sensor"]["single_mode_coupling"] = False
    # the python-control model starts from rest: compare without the structure preroll
    dist1 = dist.drop_vars(["structure_wind_force_preroll", "structure_ground_acceleration_preroll"])
    ours, t_ours = None, np.inf
    for _ in range(args.repeat):
        del ours
        ours, t = run_ours(single, dist1, plants, loms, transforms, noise=False)
        t_ours = min(t_ours, t)
    print(f"ours, single-rate (all 4 kHz):    {t_ours:.3f} s  real-time factor {args.seconds / t_ours:.1f}; "
          f"FT residual rms {ours['residual_opd_rms'].values.max() * 1e9:.1f} nm")

    print(f"  single-rate / 2-core floor of the multi-rate work {t_ours / (f1 / 2):.2f}")
    if args.skip_peer:
        return
    arm_models = build_arms(telescopes=[single["telescopes"]["UT"]] * args.arms,
                            telescope_names=["UT"] * args.arms, stations=STATIONS[:args.arms], plants=plants,
                            loms=loms, transforms=transforms, control=c, source=single["source"],
                            atmosphere=single["atmosphere"])
    t0 = time.perf_counter()
    sys = peer_system(arm_models, single)
    t_build = time.perf_counter() - t0
    u = peer_inputs(arm_models, dist1)
    t0 = time.perf_counter()
    resp = ct.forced_response(sys, T=np.arange(n_t) / fs, U=u)
    t_peer = time.perf_counter() - t0
    y = np.asarray(resp.outputs)
    nz = ours.sizes["beam_state"]
    z_peer = y[:args.arms * nz].reshape(args.arms, nz, n_t)
    path_peer = y[args.arms * nz:]
    z_ours = ours["beam_state_closed_loop"].values
    path_ours = ours["path_opd"].values
    err_z = np.abs(z_peer - z_ours).max() / np.abs(z_ours).max()
    err_p = np.abs(path_peer - path_ours).max() / np.abs(path_ours).max()
    print(f"python-control: interconnect {t_build:.2f} s ({sys.nstates} states, {sys.ninputs} inputs, "
          f"{sys.noutputs} outputs), forced_response {t_peer:.2f} s")
    print(f"ratio forced_response / ours (single-rate) = {t_peer / t_ours:.1f}x (target >= 20x); "
          f"(interconnect + forced_response) / ours = {(t_build + t_peer) / t_ours:.1f}x")
    print(f"max relative difference: beam states {err_z:.2e}, path OPD {err_p:.2e}")


if __name__ == "__main__":
    main()
