"""The report figures of issue 16 ("the missing figures"), built from small synthetic models: the fringe-tracking
loop's Bode / rejection figure, the LOM heat map, the structural mode shapes, the block diagram as SVG and the
Figure-8 panel laid out for any number of cases. Each test checks the plotted data against the model it shows."""

from __future__ import annotations

import json
import re
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import xarray as xr

from imod.control.controller import (
    Controller,
    FringeTracker,
    frequency_response,
    loop_margins,
    loop_transfer_functions,
)
from imod.control.delay_line import DelayLine
from imod.control.figures import fringe_tracker_from_attrs, loop_figure, margins_text, measured_rejection
from imod.control.fringe_sensor import FringeSensor
from imod.control.loop import simulate_fringe_tracking
from imod.report.html import PAGE_DPI, PAGE_WIDTH_PX, png_bytes


def _ft(kind: str = "PI", ki: float = 0.25, kp: float = 0.1, photons: float = np.inf) -> FringeTracker:
    sensor = FringeSensor(wavelength_m=1.65e-6, bandwidth_m=0.3e-6, sample_rate_hz=1000.0, latency_samples=1,
                          photons_per_sample=photons, visibility=0.8, read_noise_e=10.0)
    return FringeTracker(sensor=sensor, controller=Controller(kind=kind, integral_gain=ki, proportional_gain=kp),
                         delay_line=DelayLine(piezo_frequency_hz=300.0, piezo_damping=0.7, carriage_bandwidth_hz=2.0),
                         simulation_rate_hz=4000.0, fringe_tracking=True, reference_arm=1, acquisition=True)


def _by_gid(fig, gid):
    return [a for ax in fig.axes for a in ax.get_children() if a.get_gid() == gid]


def _png_size(png: bytes) -> tuple[int, int]:
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", png[16:24])


# ------------------------------------------------------------------------------------------ fringe-tracking loop


@pytest.fixture(scope="module")
def closed_loop_record():
    """A short closed-loop record of one baseline: random-walk piston (PSD ~ f^-2), noisy sensor."""
    ft = _ft(photons=2000.0)
    rng = np.random.default_rng(3)
    n = 16384
    piston = np.cumsum(rng.standard_normal((2, n)), axis=1) * 2e-9
    return ft, simulate_fringe_tracking(piston, ft, rng=rng)


@pytest.mark.parametrize("kind,ki,kp", [("PI", 0.25, 0.1), ("I", 0.25, 0.0)])
def test_bode_figure_plots_the_loop_model_and_annotates_its_margins(kind, ki, kp):
    ft = _ft(kind, ki, kp)
    fig = loop_figure(ft)
    mg = loop_margins(ft)
    (box,) = _by_gid(fig, "margins")
    text = box.get_text()
    assert text == margins_text(mg)
    pm = float(re.search(r"PM = ([-\d.]+)°", text).group(1))
    gm = float(re.search(r"GM = ([-\d.]+) dB", text).group(1))
    fc = float(re.search(r"f_c = ([-\d.]+) Hz", text).group(1))
    assert pm == pytest.approx(mg["phase_margin_deg"], abs=0.05) and 30.0 < pm < 90.0
    assert gm == pytest.approx(mg["gain_margin_db"], abs=0.05) and gm > 3.0
    assert fc == pytest.approx(mg["gain_crossover_hz"], abs=0.05)
    (cross,) = _by_gid(fig, "crossover")
    assert cross.get_xdata()[0] == mg["gain_crossover_hz"] and cross.get_ydata()[0] == 0.0
    # every plotted point of |S|, |T| and |L| is the discrete loop model's: S = 1/(1+L), T = L/(1+L)
    (s_line,), (t_line,), (l_line,) = _by_gid(fig, "S_model"), _by_gid(fig, "T_model"), _by_gid(fig, "L_mag")
    f = s_line.get_xdata()
    assert f.max() == pytest.approx(0.5 * ft.sensor_rate_hz) and f.size > 100
    L = frequency_response(loop_transfer_functions(ft)["open_loop"], f)
    np.testing.assert_allclose(10 ** (s_line.get_ydata() / 20), 1 / np.abs(1 + L), rtol=1e-6)
    np.testing.assert_allclose(10 ** (t_line.get_ydata() / 20), np.abs(L / (1 + L)), rtol=1e-6)
    np.testing.assert_allclose(10 ** (l_line.get_ydata() / 20), np.abs(L), rtol=1e-9)
    # an integrator rejects the lowest frequencies: |S| -> 0, |T| -> 1, and |L| = 1 at the annotated crossover
    s_db = s_line.get_ydata()
    assert s_db[0] < -30.0 and abs(t_line.get_ydata()[0]) < 0.01
    assert np.all(np.diff(s_db[f < mg["gain_crossover_hz"] / 3]) > 0)
    assert float(np.interp(mg["gain_crossover_hz"], f, l_line.get_ydata())) == pytest.approx(0.0, abs=0.05)


def test_attrs_of_a_record_rebuild_its_loop_and_the_measured_rejection_follows_s(closed_loop_record):
    ft, cl = closed_loop_record
    ft2 = fringe_tracker_from_attrs(cl.attrs)
    assert loop_margins(ft2)["phase_margin_deg"] == cl.attrs["phase_margin_deg"]
    assert loop_margins(ft2)["gain_crossover_hz"] == cl.attrs["gain_crossover_hz"]
    (m,) = measured_rejection(cl)
    assert m["label"] == "baseline (0,1)" and m["frequency"].max() <= 500.0
    np.testing.assert_allclose(m["ratio"], m["psd_residual"] / m["psd_open"])
    # below the crossover the disturbance dominates: the measured ratio is |S|^2 (Welch scatter: within 3 dB)
    sel = (m["frequency"] > 3.0) & (m["frequency"] < 20.0)
    s2 = np.abs(1 / (1 + frequency_response(loop_transfer_functions(ft)["open_loop"], m["frequency"][sel]))) ** 2
    assert abs(np.median(10 * np.log10(m["ratio"][sel] / s2))) < 3.0
    assert m["noise_psd"] > 0
    fig = loop_figure(ft2, [m])
    (meas,) = _by_gid(fig, "S_measured")
    np.testing.assert_allclose(meas.get_ydata(), 10 * np.log10(m["ratio"]))
    (budget,) = _by_gid(fig, "residual_model")
    L = frequency_response(loop_transfer_functions(ft)["open_loop"], m["frequency"])
    np.testing.assert_allclose(budget.get_ydata(), np.abs(1 / (1 + L)) ** 2 * m["psd_open"]
                               + np.abs(L / (1 + L)) ** 2 * m["noise_psd"], rtol=1e-6)
    png = png_bytes(fig, dpi=PAGE_DPI, tight=False)
    assert _png_size(png)[0] == PAGE_WIDTH_PX


def test_report_loop_section_shows_the_loop_of_the_cases(closed_loop_record):
    from imod.report.cases import loop_section

    _, cl = closed_loop_record
    open_cl = cl.copy()
    open_cl.attrs = dict(cl.attrs, fringe_tracking=0)
    html = loop_section({"on": {"closed_loop": cl}, "off": {"closed_loop": open_cl}})
    assert html.count("<img") == 1 and "Cases on, off" in html and "data:image/png;base64," in html
    assert loop_section({"x": {"closed_loop": xr.Dataset(attrs={"model": "integrated"})}}) == ""


# ---------------------------------------------------------------------------------------------- LOM heat map


def _lom() -> xr.Dataset:
    states = ["dv", "dw", "dR", "Z1", "Z2", "Z3", "Z4", "Z5", "dX_coude_focus", "dY_coude_focus"]
    perts = [f"{e}_{d}" for e in ("M1", "M2") for d in ("tx", "ty", "tz", "rx", "ry", "rz")]
    punits = ["m" if p[-2] == "t" else "rad" for p in perts]
    rng = np.random.default_rng(1)
    scale = np.array([1e-1, 1e-1, 1e-2, 2, 4, 4, 1e-2, 1e-3, 700, 700])[:, None]
    sens = rng.standard_normal((len(states), len(perts))) * scale * np.where(np.array(punits) == "rad", 10.0, 1.0)
    sens[7, 6:] = 0.0                                                      # a zero row within a block
    return xr.Dataset({"sensitivity": (("beam_state", "perturbation"), sens)},
                      coords={"beam_state": states, "perturbation": perts,
                              "beam_state_unit": ("beam_state", ["m"] * len(states)),
                              "perturbation_unit": ("perturbation", punits)}, attrs={"train": "T"})


def test_lom_heat_map_shows_the_matrix_normalised_per_block():
    from imod.optics.figures import lom_blocks, lom_heatmap_figure

    ds = _lom()
    blocks = lom_blocks(ds)
    assert [t for t, _ in blocks["groups"]][0].startswith("pupil") and len(blocks["groups"]) == 4
    assert [u for u, _ in blocks["units"]] == ["m", "rad"]
    fig = lom_heatmap_figure(ds)
    (im,) = _by_gid(fig, "lom")
    img = np.asarray(im.get_array())
    assert img.shape == ds["sensitivity"].shape
    assert im.get_cmap().name == "RdBu_r" and im.get_clim() == (-1.0, 1.0)
    sens = ds["sensitivity"].values
    mcols = ds["perturbation_unit"].values == "m"
    for (_, rows), scale in zip(blocks["groups"], blocks["scale"], strict=True):
        for cols, s in ((mcols, scale[0]), (~mcols, scale[1])):
            assert s == np.abs(sens[np.ix_(rows, np.flatnonzero(cols))]).max()
    # the rows are in group order (here the dataset's order): image = sensitivity / its block's max |.|
    order = np.concatenate([rows for _, rows in blocks["groups"]])
    np.testing.assert_array_equal(order, np.arange(len(order)))
    expect = np.empty_like(sens)
    for (_, rows), scale in zip(blocks["groups"], blocks["scale"], strict=True):
        expect[rows] = sens[rows] / np.where(mcols, scale[0], scale[1])
    np.testing.assert_allclose(img, expect, rtol=1e-12)
    assert np.abs(img).max() == 1.0 and np.all(img[7, 6:] == 0)
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert labels == list(ds["beam_state"].values)
    assert "÷ max" in fig.axes[1].get_xlabel() or "÷ max" in fig.axes[1].get_ylabel()


def test_lom_figure_file_fits_the_page_and_the_report_embeds_it(tmp_path):
    from imod.optics.figures import lom_figure
    from imod.report.cases import lom_section

    path = tmp_path / "telescopes" / "T" / "optics" / "lom_sensitivity.png"
    path.parent.mkdir(parents=True)
    lom_figure(_lom(), str(path))
    w, h = _png_size(path.read_bytes())
    assert 900 <= w <= PAGE_WIDTH_PX and h > 300
    html = lom_section([str(path)])
    assert html.startswith("<h2>Optical sensitivity") and html.count("<img") == 1 and "the T train" in html
    assert lom_section([]) == ""


# ---------------------------------------------------------------------------------------------- mode shapes


def _modal() -> xr.Dataset:
    """A small frame: node 0 fixed (no DOFs), nodes 1..7 with 6 DOFs each; 3 modes."""
    rng = np.random.default_rng(2)
    xyz = np.column_stack([np.zeros(8), np.linspace(0, 1, 8), np.linspace(0, 7, 8)])
    ids = np.arange(10, 18)
    dof_node = np.repeat(ids[1:], 6)
    dof_index = np.tile(np.arange(6), 7)
    shapes = rng.standard_normal((dof_node.size, 3)) * 1e-3
    return xr.Dataset(
        {"node_id": ("node", ids), "node_xyz": (("node", "axis3"), xyz), "dof_node": ("dof", dof_node),
         "dof_index": ("dof", dof_index), "mode_shape": (("dof", "mode"), shapes),
         "frequency": ("mode", [2.5, 7.25, 11.0]), "effective_mass": (("mode", "axis3"), [[10.0, 0, 5], [0, 50, 0],
                                                                                           [1, 1, 1]]),
         "rigid_mass": ("axis3", [100.0, 100.0, 100.0])},
        coords={"axis3": ["x", "y", "z"]}, attrs={"telescope": "T"})


def test_mode_shapes_draw_the_scaled_modal_translations():
    from imod.structure.figures import MODE_SHAPE_FRACTION, mode_shapes_figure, mode_translations

    modal = _modal()
    fig = mode_shapes_figure(modal, n_modes=6)
    assert len(fig.axes) == 3                                        # at most the modes stored
    xyz = modal["node_xyz"].values
    phi = modal["mode_shape"].values[:, 0]
    u = np.zeros_like(xyz)
    u[1:] = phi.reshape(7, 6)[:, :3]                                 # node 0 fixed; rows of node i: 6 (i-1) ...
    _, u_lib = mode_translations(modal, 0)
    np.testing.assert_array_equal(u_lib, u)
    s = MODE_SHAPE_FRACTION * np.linalg.norm(xyz.max(0) - xyz.min(0)) / np.linalg.norm(u, axis=1).max()
    (sc,) = _by_gid(fig, "mode0")
    drawn = np.column_stack(sc._offsets3d)
    np.testing.assert_allclose(drawn, xyz + s * u, rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(drawn - xyz, axis=1).max() == pytest.approx(MODE_SHAPE_FRACTION * np.linalg.norm(
        xyz.max(0) - xyz.min(0)))
    title = fig.axes[0].get_title()
    assert "mode 1: 2.50 Hz" in title and "10.0/0.0/5.0 %" in title and f"scale {s:.3g}" in title
    assert "mode 2: 7.25 Hz" in fig.axes[1].get_title() and "0.0/50.0/0.0 %" in fig.axes[1].get_title()


def test_reduction_figures_write_the_mode_shapes(tmp_path):
    from imod.structure.figures import reduction_figures

    paths = reduction_figures(tmp_path, f_grid=np.array([1.0]), Gf=None, Gr=None, inputs=[], outputs=[],
                              hsv=np.zeros(0), order=None, rms={}, modal=_modal(), channels=[], psd_outputs=[])
    assert tmp_path / "mode_shapes.png" in paths
    assert _png_size((tmp_path / "mode_shapes.png").read_bytes())[0] <= PAGE_WIDTH_PX


def test_wireframe_edges_follow_a_chain_of_nodes():
    from imod.structure.figures import wireframe_edges

    xyz = np.column_stack([np.zeros(6), np.zeros(6), [0.0, 1.0, 2.0, 3.0, 10.0, 11.0]])
    edges = {tuple(e) for e in wireframe_edges(xyz)}
    assert {(0, 1), (1, 2), (2, 3), (4, 5)} <= edges and (3, 4) in edges        # spanning tree joins the parts
    assert (0, 2) not in edges and (0, 5) not in edges


# -------------------------------------------------------------------------------------------- block diagram


def _model():
    from imod.integrated.ports import Block, Model, Port

    m = Model("small")
    m.add(Block("wind", "disturbance", {}, {"f": Port("f", 3, 4000.0, "N")}))
    m.add(Block("tel", "plant", {"f": Port("f", 3, 4000.0, "N"), "u": Port("u", 2, 4000.0, "m")},
                {"q": Port("q", 2, 4000.0, "m")}))
    m.add(Block("ctrl", "controller", {"q": Port("q", 2, 4000.0, "m")}, {"u": Port("u", 2, 4000.0, "m")}))
    m.add(Block("out", "output", {"q": Port("q", 2, 4000.0, "m")}, {}))
    for a, b in (("wind.f", "tel.f"), ("tel.q", "ctrl.q"), ("ctrl.u", "tel.u"), ("tel.q", "out.q")):
        m.connect(a, b)
    return m


def test_block_diagram_svg_is_scalable_xml_and_reproducible(tmp_path):
    from imod.integrated.diagram import draw_block_diagram

    m = _model()
    path = tmp_path / "d" / "diagram.svg"
    draw_block_diagram(m, str(path), title="small model")
    data = path.read_bytes()
    root = ET.fromstring(data)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    box = [float(v) for v in root.attrib["viewBox"].split()]
    assert len(box) == 4 and box[2] > 0 and box[3] > 0
    assert not root.findall(".//{http://www.w3.org/2000/svg}image")            # vector only, no embedded raster
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 20
    again = tmp_path / "again.svg"
    draw_block_diagram(m, str(again), title="small model")
    assert again.read_bytes() == data                                          # no date, fixed ids
    png = tmp_path / "diagram.png"
    draw_block_diagram(m, str(png), title="small model")                       # PNG still on request
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_integrated_page_embeds_the_diagram_as_svg_at_page_width():
    from imod.report.integrated import DIAGRAM_TITLE, _diagram, _figure_html, diagram_svg

    cl = xr.Dataset(attrs={"block_model": json.dumps(_model().to_dict())})
    svg = diagram_svg(cl, "c")
    assert ET.fromstring(svg).tag.endswith("svg")
    html = _figure_html(DIAGRAM_TITLE, _diagram(cl, "c"))
    assert "data:image/svg+xml;base64," in html and "style='width:100%'" in html
    assert "data:image/png" not in html


# ----------------------------------------------------------------------------------------------- Figure 8


def _vinci(case_index: int, n_scans: int = 3, fps: int = 64) -> xr.Dataset:
    rng = np.random.default_rng(case_index)
    i1 = 1.0 + 0.1 * rng.standard_normal(n_scans * fps)
    return xr.Dataset({"I1": ("frame", i1)},
                      attrs={"n_scans": n_scans, "frames_per_scan": fps, "fringe_tracking": case_index % 2})


@pytest.mark.parametrize("n_cases", [1, 2, 4, 7])
def test_figure8_fits_the_page_for_any_number_of_cases(n_cases):
    from imod.report.cases import FIGURE8_MAX_COLUMNS, figure8, figure8_figure

    data = {f"case{i}": {"vinci": _vinci(i)} for i in range(n_cases)}
    fig = figure8_figure(data, scans_to_plot=2)
    rows = -(-n_cases // FIGURE8_MAX_COLUMNS)
    w_in, h_in = fig.get_size_inches()
    assert w_in * PAGE_DPI == PAGE_WIDTH_PX
    for case in data:                                                   # every case has its axes: 2 scans
        axes = [ax for ax in fig.axes if (ax.get_gid() or "").startswith(f"{case}/")]
        assert [ax.get_gid() for ax in axes] == [f"{case}/scan1", f"{case}/scan2"]
        assert axes[0].get_title().startswith(f"{case}: ")
        np.testing.assert_allclose(axes[1].lines[0].get_ydata(), data[case]["vinci"]["I1"].values[64:128]
                                   / data[case]["vinci"]["I1"].values.mean())
    assert len(fig.axes) == 2 * n_cases
    png = png_bytes(fig, dpi=PAGE_DPI, tight=False)
    w, h = _png_size(png)
    assert w <= PAGE_WIDTH_PX and h == pytest.approx(h_in * PAGE_DPI, abs=1)
    assert h_in == pytest.approx(rows * (1.25 * 2 + 0.55) + 0.45)
    import base64

    uri = figure8(data, 2)
    assert _png_size(base64.b64decode(uri.split(",", 1)[1]))[0] <= PAGE_WIDTH_PX
