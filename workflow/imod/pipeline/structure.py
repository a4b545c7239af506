"""Pipeline stages of the structure chain (config slices and files in, datasets/files out).

fem_export_stage → ``fem.*`` (Matrix Market K/M + node/DOF tables: the FE export the pipeline imports),
modal_stage → ``modal.nc``, plant_stage → ``plant_full.nc``, reduction_stage → ``plant_reduced.nc`` + figures.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import xarray as xr

from imod.io.netcdf import var
from imod.progress import Progress
from imod.structure import loads as dist
from imod.structure.external import check_tables, fem_params, geometry_variables, read_external
from imod.structure.fem_io import modal_dataset, modal_set_from_dataset, read_modal, write_matrix_market, write_uff
from imod.structure.modal import FEMError
from imod.structure.params import Reduction, Structure, StructureModel, StructureTables
from imod.structure.reduction import (
    balanced_truncation,
    freqresp,
    frequency_grid,
    hinf_on_grid,
    modal_freqresp,
    output_psd,
    rms_from_psd,
    select_modes,
)
from imod.structure.smi import modal_state_space, projections, state_labels, to_statespace, zoh_block_diagonal
from imod.structure.telescope import build_telescope_frame

log = logging.getLogger(__name__)


def fem_export_stage(prefix: str | Path, *, structure: dict) -> list[Path]:
    """Build the parametric telescope frame and write it in the configured FE export format."""
    st = Structure.from_config(structure)
    frame, groups = build_telescope_frame(StructureModel.from_config(structure["model"]), st.altitude_deg)
    log.info("telescope frame: %d nodes, %d elements", len(frame.node_ids), len(frame.elements))
    paths = write_matrix_market(frame, prefix, groups=groups)
    return paths


def modal_stage(prefix: str | Path | None, *, structure: dict, telescope: str, root: str | Path = ".") -> xr.Dataset:
    """Import the FE export (real import path) and solve/collect the lowest modes → ``modal.nc``.

    With ``structure.fem`` the external FE file is read instead (``prefix`` unused), every input contract checked
    (:func:`imod.structure.external.read_external`).
    """
    st = Structure.from_config(structure)
    fem = fem_params(structure, telescope)
    progress = Progress("structure modal stage")
    progress.start(f"telescope {telescope}: lowest {st.n_modes} modes of the "
                   + (f"external FE model {fem.file} ({fem.format})" if fem is not None
                      else f"parametric frame export ({st.fem_format})"))
    if fem is not None:
        ms = read_external(fem, st.n_modes, root=root)
    else:
        ms = read_modal(prefix, fmt=st.fem_format, n_modes=st.n_modes)
    log.info("%d modes, %.3f .. %.3f Hz", ms.n_modes, ms.frequency_hz[0], ms.frequency_hz[-1])
    ds = modal_dataset(ms, telescope=telescope)
    ds.attrs["altitude_deg"] = float(st.altitude_deg)
    if fem is not None:
        ds.attrs.update(fem_file=fem.file, fem_format_external=fem.format)
    progress.finish(f"{ms.n_modes} modes, {ms.frequency_hz[0]:.3f} .. {ms.frequency_hz[-1]:.3f} Hz, "
                    f"{ms.node_ids.size} nodes, {ms.dof_node.size} DOF")
    return ds


def _plant_dataset(A, B, C, D, Ad, Bd, *, inputs, outputs, states, in_units, out_units, dt_s, title) -> xr.Dataset:
    ds = xr.Dataset(
        {"A": var(A, ("state", "state2"), "s-1", "continuous state matrix (states: modal q [kg0.5 m], qdot)"),
         "B": var(B, ("state", "input"), "1", "continuous input matrix (input units per input)"),
         "C": var(C, ("output", "state"), "1", "output matrix (output units per output)"),
         "D": var(D, ("output", "input"), "1", "feed-through matrix"),
         "Ad": var(Ad, ("state", "state2"), "1", "discrete state matrix, exact zero-order hold"),
         "Bd": var(Bd, ("state", "input"), "1", "discrete input matrix, exact zero-order hold")},
        coords={"state": ("state", list(states)), "state2": ("state2", list(states)),
                "input": ("input", list(inputs)), "output": ("output", list(outputs)),
                "input_units": ("input", list(in_units)), "output_units": ("output", list(out_units))})
    ds.attrs.update(dt_s=float(dt_s), plant=title,
                    formulation="fixed base, relative motion; force inputs [N], ground acceleration [m s-2]; "
                                "outputs displacement relative to the ground [m, rad]")
    return ds


def plant_stage(modal: xr.Dataset, *, structure: dict, root: str | Path = ".") -> xr.Dataset:
    """SMI: projections from the I/O tables and the full modal state space (continuous + exact ZOH)."""
    st = Structure.from_config(structure)
    t = StructureTables.from_config(structure["tables"])
    ms = modal_set_from_dataset(modal, source="modal.nc")
    r = Path(root)
    check_tables(ms, t, root=r)          # every id in the model, rigid fits well posed (line numbers in messages)
    pr = projections(ms, loads=r / t.loads, mirrors=r / t.mirrors,
                     virtual=r / t.virtual_nodes if t.virtual_nodes else None,
                     outputs=r / t.outputs if t.outputs else None)
    cases = list(structure["wind_load_cases"])
    sets = [i[len("wind_"):] for i in pr["inputs"] if i.startswith("wind_")]
    if sorted(cases) != sorted(sets):
        raise FEMError(f"{t.loads}: load sets {sets} differ from the config wind_load_cases {cases}")
    zeta = st.damping_ratio
    A, B, C, D = modal_state_space(ms.frequency_hz, zeta, pr["Bq"], pr["Cq"])
    dt = st.dt_s
    Ad, Bd = zoh_block_diagonal(A, B, dt)
    ds = _plant_dataset(A, B, C, D, Ad, Bd, inputs=pr["inputs"], outputs=pr["outputs"],
                        states=state_labels(ms.n_modes), in_units=pr["input_units"], out_units=pr["output_units"],
                        dt_s=dt, title="full")
    ds["frequency"] = var(ms.frequency_hz, "mode", "Hz", "natural frequency of the modes in the plant")
    ds["Bq"] = var(pr["Bq"], ("mode", "input"), "kg-0.5", "modal input matrix Phi^T P_L | -Gamma")
    ds["Cq"] = var(pr["Cq"], ("output", "mode"), "kg-0.5", "modal output matrix P_S Phi")
    ds.attrs["damping_ratio"] = float(zeta)
    return ds


def plant_statespace(ds: xr.Dataset, *, discrete: bool = False):
    """python-control ``StateSpace`` (continuous, or discrete with dt) of a stored plant, with labels."""
    kw = {"inputs": [str(v) for v in ds["input"].values], "outputs": [str(v) for v in ds["output"].values],
          "states": [str(v) for v in ds["state"].values]}
    if discrete:
        return to_statespace(ds["Ad"].values, ds["Bd"].values, ds["C"].values, ds["D"].values,
                             dt=ds.attrs["dt_s"], **kw)
    return to_statespace(ds["A"].values, ds["B"].values, ds["C"].values, ds["D"].values, **kw)


def input_psds(f_hz, inputs, *, wind: dict, seismic: dict, load_cases: dict, root=".") -> dict[str, np.ndarray]:
    """PSD per plant input (wind sets [N²/Hz], ground x, y, z [(m/s²)²/Hz]), keyed by input label."""
    w = dist.wind_psds(f_hz, wind, load_cases)
    s = dist.seismic_psd(f_hz, seismic, root=root)
    out = {}
    for name in inputs:
        out[name] = w[name[len("wind_"):]] if name.startswith("wind_") else s
    return out


def reduction_stage(plant: xr.Dataset, modal: xr.Dataset, *, structure: dict, wind: dict, seismic: dict,
                    root: str | Path = ".", figures_dir: str | Path | None = None) -> xr.Dataset:
    """Reduce the full plant with every step recorded, and check it (H∞ vs bound, PSD rms, Bode figures)."""
    red = Reduction.from_config(structure.get("reduction"))
    freq = plant["frequency"].values
    zeta = plant.attrs["damping_ratio"]
    Bq, Cq = plant["Bq"].values, plant["Cq"].values
    inputs = [str(v) for v in plant["input"].values]
    outputs = [str(v) for v in plant["output"].values]
    progress = Progress("structure reduction", steps=["mode selection", "balanced truncation", "frequency responses",
                                                      "output PSDs", "figures"])
    progress.start(f"{freq.size} modes, {len(inputs)} inputs, {len(outputs)} outputs")
    progress.begin("mode selection")
    cum = modal["effective_mass_cumulative"].values if "effective_mass_cumulative" in modal else None
    keep, record = select_modes(freq, cum, remove_modes=red.remove_modes, max_frequency_hz=red.max_frequency_hz,
                                effective_mass_target=red.effective_mass_target)
    f_grid = frequency_grid(freq, f_max_hz=red.check_max_frequency_hz)
    S_in = input_psds(f_grid, inputs, wind=wind, seismic=seismic, load_cases=structure["wind_load_cases"], root=root)
    in_rms = np.array([np.sqrt(np.trapezoid(S_in[i], f_grid)) for i in inputs])
    scale_in = np.where(in_rms > 0, in_rms, 1.0)            # balanced truncation on rms-scaled inputs
    A, B, C, D = modal_state_space(freq[keep], zeta, Bq[keep], Cq[:, keep])
    labels = state_labels(int(keep.sum()), np.flatnonzero(keep) + 1)
    hsv = np.zeros(0)
    bound = 0.0
    if red.balanced_truncation:
        progress.begin("balanced truncation", f"{A.shape[0]} states of {int(keep.sum())} kept modes")
        bt = balanced_truncation(A, B * scale_in, C, D * scale_in, order=red.order,
                                 error_bound_relative=red.error_bound_relative, dc_correction=red.dc_correction,
                                 rigid_frequency_hz=red.rigid_frequency_hz)
        A, B, C, D = bt["A"], bt["B"] / scale_in, bt["C"], bt["D"] / scale_in
        hsv, bound = bt["hsv"], bt["error_bound"]
        labels = ([f"rigid{i + 1}" for i in range(bt["n_rigid"])]
                  + [f"balanced{i + 1}" for i in range(bt["order_elastic"])])
        record.update(balanced_truncation=True, order_elastic=bt["order_elastic"], n_rigid=bt["n_rigid"],
                      method=bt["method"])
    dt = plant.attrs["dt_s"]
    Ad, Bd = zoh_block_diagonal(A, B, dt)
    ds = _plant_dataset(A, B, C, D, Ad, Bd, inputs=inputs, outputs=outputs, states=labels,
                        in_units=list(plant["input_units"].values), out_units=list(plant["output_units"].values),
                        dt_s=dt, title="reduced")
    # quality checks -------------------------------------------------------------------------------------------
    progress.begin("frequency responses", f"full ({freq.size} modes) and reduced ({A.shape[0]} states) plants on "
                                          f"{f_grid.size} frequencies, {len(outputs)} x {len(inputs)}")
    Gf = modal_freqresp(freq, zeta, Bq, Cq, f_grid)
    Gr = freqresp(A, B, C, D, f_grid)
    err_scaled, k = hinf_on_grid((Gf - Gr) * scale_in)
    rms = {}
    progress.begin("output PSDs", "wind and seismic input groups")
    for kind, sel in (("wind", [i for i, n in enumerate(inputs) if n.startswith("wind_")]),
                      ("seismic", [i for i, n in enumerate(inputs) if n.startswith("ground_")])):
        S = np.column_stack([S_in[inputs[i]] for i in sel])
        pf = output_psd(Gf[:, :, sel], S)
        prd = output_psd(Gr[:, :, sel], S)
        rf, rr = rms_from_psd(f_grid, pf), rms_from_psd(f_grid, prd)
        pe = output_psd((Gf - Gr)[:, :, sel], S)
        rms[kind] = (rf, rr, rms_from_psd(f_grid, pe), pf, prd)
        u = "m or rad (output_units)"
        ds[f"rms_full_{kind}"] = var(rf, "output", u, f"output rms of the full plant under the {kind} input PSDs")
        ds[f"rms_reduced_{kind}"] = var(rr, "output", u, f"output rms of the reduced plant under the {kind} input")
        ds[f"rms_error_{kind}"] = var(rms[kind][2], "output", u, f"rms of the full-minus-reduced output ({kind})")
    ds["hankel_singular_values"] = var(hsv, "hankel", "1",
                                       "Hankel singular values of the rms-input-scaled elastic part (descending)")
    ds["input_scale"] = var(scale_in, "input", "input units", "input scaling used for balancing (input rms)")
    ds["mode_kept"] = var(keep.astype(np.int8), "mode", "1", "1 if the mode survived mode removal/selection")
    ds["frequency"] = var(freq, "mode", "Hz", "natural frequencies of the full plant")
    geo = geometry_variables(modal)             # external FE model only: node geometry for the integrated stage
    for gname, gvar in geo.get("vars", {}).items():
        ds[gname] = gvar
    ds.attrs.update(geo.get("attrs", {}))
    ds.attrs.update(error_bound=float(bound), hinf_error_grid=float(err_scaled),
                    hinf_error_frequency_hz=float(f_grid[k]), reduction_steps=json.dumps(record, sort_keys=True),
                    error_norm="H-infinity on the rms-input-scaled system: sigma_max((G - Gr)(f) diag(input_scale))")
    log.info("reduction: %s; H-inf error on grid %.4g <= bound %.4g", record, err_scaled, bound)
    if figures_dir is not None:
        from imod.structure.figures import reduction_figures

        progress.begin("figures", str(figures_dir))
        reduction_figures(Path(figures_dir), f_grid=f_grid, Gf=Gf, Gr=Gr, inputs=inputs, outputs=outputs,
                          hsv=hsv, order=record.get("order_elastic"), rms=rms, modal=modal,
                          channels=red.bode_channels, psd_outputs=red.psd_outputs)
    progress.finish(f"{ds.sizes['state']} states, H-inf error on grid {err_scaled:.4g} <= bound {bound:.4g}")
    return ds


def export_uff(modal: xr.Dataset, path: str | Path) -> None:
    """Write a modal artefact as UFF (datasets 15 + 55), e.g. for exchange with other tools."""
    write_uff(modal_set_from_dataset(modal), path)
