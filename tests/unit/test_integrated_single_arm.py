"""Single-arm cases (issue: "1-8 arms of mixed UT/AT/SID"): one telescope's per-arm subsystem of the integrated model
(structure + optics + fast tip/tilt + lateral pupil), no fringe tracking, no VINCI/FITS/DRS.

- the stage with one arm equals arm 0 of a two-arm run of the same disturbances (the arms are independent apart from
  fringe tracking, which does not feed back into the beam state), has no ``baseline`` dimension and a consistent
  wiring without fringe sensor, OPD controller and delay line;
- config validation: a single arm must run the integrated model; the pair/arm-index keys do not apply to it; the
  checks of cases with >= 2 arms are unchanged;
- a Snakemake dry run of a config with only a single-arm UT case plans closed_loop.nc and integrated_report.html
  and nothing of VINCI, FITS or DRS for it;
- the single-arm report page builds without vinci.nc.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from imod.config.cases import ConfigError, is_integrated, resolve_cases
from imod.report.integrated import build_integrated_report, model_from_dict

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())

#: variables computed per arm (no dependence on the other arms); compared between the 1- and 2-arm runs
PER_ARM = ["beam_state_closed_loop", "beam_state_open_loop_rms", "beam_state_structure_rms", "image_open_loop",
           "image_closed_loop", "tiptilt_rotation", "lateral_pupil_rotation", "piston_open_loop", "piston_opd"]


def _single_control(integrated_sim):
    """The synthetic-model control slice with the pair keys pointing at arm 1 (absent in a 1-arm case) and a scan
    modulation that would fail on arm 1: none of them may be used with one arm."""
    c = integrated_sim.control(lateral_gain=0.3)
    c["reference_arm"] = 1
    c["scan_modulation"] = {"arm": 1, "peak_to_valley_m": 2e-6, "period_s": 0.5}
    return c


@pytest.fixture(scope="module")
def runs(integrated_sim):
    d = integrated_sim.dist(n=8000, n_arm=2)
    one = integrated_sim.run(d.isel(arm=[0]), _single_control(integrated_sim), n_arm=1, m10=True)
    two = integrated_sim.run(d, _single_control(integrated_sim), n_arm=2, m10=True)
    return one, two


def test_single_arm_equals_arm0_of_a_pair(runs):
    one, two = runs
    assert one.sizes["arm"] == 1 and two.sizes["arm"] == 2
    for k in PER_ARM:
        a, b = one[k].values[0], two[k].values[0]
        assert a.shape == b.shape, k
        scale = np.abs(b).max()
        assert scale > 0, k
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale, err_msg=k)
    assert [str(s) for s in one["beam_state"].values] == [str(s) for s in two["beam_state"].values]
    for key in ("arm0_tiptilt_spec", "arm0_tiptilt_scale_m_per_rad", "arm0_lateral_pupil_actuator"):
        assert one.attrs[key] == two.attrs[key]


def test_single_arm_has_no_fringe_tracking_and_no_baseline(integrated_sim, monkeypatch):
    import imod.control.loop as loop

    def boom(*a, **k):
        raise AssertionError("fringe tracking simulated for a single arm")

    monkeypatch.setattr(loop, "simulate_fringe_tracking", boom)
    one = integrated_sim.run(integrated_sim.dist(n=4000, n_arm=1), _single_control(integrated_sim), n_arm=1, m10=True)
    assert "baseline" not in one.dims and "baseline" not in one.coords
    assert all("baseline" not in v.dims for v in one.variables.values())
    assert one.attrs["fringe_tracking"] == 0 and "single arm" in one.attrs["fringe_tracking_note"]
    assert "reference_arm" not in one.attrs and "scan_modulation_opd" not in one
    np.testing.assert_array_equal(one["delay_line_opd"].values, 0.0)
    np.testing.assert_array_equal(one["path_opd"].values, one["piston_opd"].values)
    # the arm piston is the closed-loop beam state's Z1 (atmosphere + structure + loop cross-coupling)
    iz1 = [str(s) for s in one["beam_state"].values].index("Z1")
    np.testing.assert_array_equal(one["piston_opd"].values, one["beam_state_closed_loop"].values[:, iz1])
    np.testing.assert_allclose(np.diff(one["time"].values), 1 / 4000.0, rtol=1e-12)
    for name, v in one.variables.items():
        if v.dtype.kind == "f":
            assert "units" in v.attrs and "long_name" in v.attrs, name


def test_single_arm_wiring_checks_and_draws(runs, tmp_path):
    from imod.integrated.diagram import draw_block_diagram

    one, _ = runs
    model = model_from_dict(json.loads(one.attrs["block_model"]))
    model.check()
    blocks = set(model.blocks)
    assert {"arm0.structure", "arm0.optics", "arm0.tt_sensor", "arm0.tt_actuator", "arm0.lp_actuator",
            "closed_loop_nc"} <= blocks
    assert not blocks & {"fringe_sensor", "opd_controller", "arm0.delay_line", "arm0.dl_hold"}
    assert not any(b.startswith("arm1.") for b in blocks)
    png = tmp_path / "diagram.png"
    draw_block_diagram(model, str(png), title="one arm")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_single_arm_report_page(runs, tmp_path):
    one, two = runs
    page = tmp_path / "integrated_report.html"
    build_integrated_report(one, None, str(page), case="single")
    text = page.read_text()
    assert text.count("data:image/png;base64,") >= 3         # piston, tilt, tip/tilt rejection
    assert text.count("data:image/svg+xml;base64,") == 1     # the block diagram, as SVG
    assert "Assembled model" in text and "Arm piston" in text and "Tip/tilt" in text
    assert "Single arm" in text and "coupling needs VINCI" in text
    assert "Fibre coupling efficiency" not in text and "residual OPD" not in text
    assert "Beam-state rms budget" in text and text.count("<tr>") == 1 + 13   # header + 13 beam states of arm 0
    with pytest.raises(ValueError, match="vinci.nc"):
        build_integrated_report(two, None, str(tmp_path / "pair.html"), case="pair")


def test_single_arm_geometry_keeps_its_delay_and_has_no_baseline():
    from imod.pipeline.geometry import geometry_stage

    cfg = resolve_cases(yaml.safe_load((ROOT / "config/config.yaml").read_text()), SCHEMA, root=ROOT)["ut_pair"]
    kw = dict(source={k: cfg["source"][k] for k in ("name", "ra_deg", "dec_deg")}, observation=cfg["observation"],
              duration_s=4.0)
    pair = geometry_stage(str(ROOT / "data/vlti_stations.csv"), array=cfg["array"], **kw)
    single_array = dict(cfg["array"], arms=cfg["array"]["arms"][:1])
    one = geometry_stage(str(ROOT / "data/vlti_stations.csv"), array=single_array, **kw)
    assert "baseline" not in one.dims and one.sizes["arm"] == 1
    # the same B_i . s per arm (a (1, 3) instead of (2, 3) matrix product: equal to rounding)
    np.testing.assert_allclose(one["delay"].values[0], pair["delay"].values[0], rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(one["station_enu"].values[0], pair["station_enu"].values[0])
    assert list(one["station"].values) == ["U1"]


# ------------------------------------------------------------------------------------------------ config validation
def _cfg(cases):
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    cfg["cases"] = cases
    return cfg


def _error(cfg):
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    return str(exc.value)


def test_single_arm_siderostat_with_piston_model_names_array_arms():
    msg = _error(_cfg({"sid1": {"array": {"arms": [{"station": "G0", "telescope": "SID"}]},
                                "control": {"model": "piston"}}}))
    assert "config key 'cases.sid1.array.arms'" in msg and "integrated" in msg and "'piston'" in msg
    # 'auto' on a telescope type without a structure is the piston model too
    msg = _error(_cfg({"sid1": {"array": {"arms": [{"station": "G0", "telescope": "SID"}]}}}))
    assert "config key 'cases.sid1.array.arms'" in msg and "'auto'" in msg


def test_single_arm_ut_validates_with_the_default_pair_keys():
    cfg = _cfg({"ut1": {"array": {"arms": [{"station": "U1", "telescope": "UT"}]},
                        "control": {"reference_arm": 7, "scan_modulation": {"arm": 5}},
                        "vinci": {"beam1_arm": 3, "beam2_arm": 4, "modulation_arm": 6}}})
    cases = resolve_cases(cfg, SCHEMA, root=ROOT)
    assert [a["station"] for a in cases["ut1"]["array"]["arms"]] == ["U1"] and is_integrated(cases["ut1"])
    # with the defaults of config.yaml (reference_arm 1, beam2_arm 1)
    cases = resolve_cases(_cfg({"ut1": {"array": {"arms": [{"station": "U1", "telescope": "UT"}]}}}), SCHEMA,
                          root=ROOT)
    assert cases["ut1"]["control"]["reference_arm"] == 1 and cases["ut1"]["vinci"]["beam2_arm"] == 1
    # a siderostat arm forced onto the integrated model is a valid single-arm case too
    sid = resolve_cases(_cfg({"s": {"array": {"arms": [{"station": "G0", "telescope": "SID"}]},
                                    "control": {"model": "integrated"}}}), SCHEMA, root=ROOT)["s"]
    assert is_integrated(sid)


def test_zero_arms_is_a_schema_error():
    msg = _error(_cfg({"none": {"array": {"arms": []}}}))
    assert "config key 'cases.none.array.arms' = []" in msg and "at least this many items: 1" in msg


def test_pair_cases_keep_their_arm_index_checks():
    two = [{"station": "U1", "telescope": "UT"}, {"station": "U3", "telescope": "UT"}]
    msg = _error(_cfg({"p": {"array": {"arms": two}, "control": {"reference_arm": 2}}}))
    assert "config key 'cases.p.control.reference_arm' = 2: must be < number of arms (2)" in msg
    msg = _error(_cfg({"p": {"array": {"arms": two}, "vinci": {"beam1_arm": 2, "modulation_arm": 3}}}))
    assert "config key 'cases.p.vinci.beam1_arm' = 2: must be < number of arms" in msg
    assert "config key 'cases.p.vinci.modulation_arm' = 3: must be < number of arms" in msg
    msg = _error(_cfg({"p": {"array": {"arms": two}, "control": {"scan_modulation": {"arm": 4}}}}))
    assert "config key 'cases.p.control.scan_modulation.arm' = 4: must be < number of arms (2)" in msg
    # a pair of siderostats keeps the piston model (no integrated-model requirement for >= 2 arms)
    cases = resolve_cases(_cfg({"sid": {"control": {"model": "piston"}}}), SCHEMA, root=ROOT)
    assert not is_integrated(cases["sid"])


# ------------------------------------------------------------------------------------------------ Snakemake planning
def _dry_run(tmp_path, cases):
    conf = tmp_path / "single.yaml"
    conf.write_text(yaml.safe_dump({"cases": cases}, sort_keys=True))
    cmd = [sys.executable, "-m", "snakemake", "-n", "--nolock", "--cores", "1", "--configfile", str(conf)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout + proc.stderr


def _planned_outputs(text):
    """Output files of the jobs a dry run would execute ('output:' lines of the job listing)."""
    out = set()
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("output:"):
            out.update(p.strip() for p in line[len("output:"):].split(","))
    return out


def test_dry_run_of_a_single_arm_ut_case_plans_only_its_closed_loop_and_report(tmp_path):
    case = "single_arm_dry_run_ut"           # a name no results/ directory has: all its jobs are planned
    text = _dry_run(tmp_path, {case: {"array": {"arms": [{"station": "U2", "telescope": "UT"}]}}})
    planned = {p for p in _planned_outputs(text) if p.startswith(f"results/cases/{case}/")}
    assert planned == {f"results/cases/{case}/{n}" for n in
                       ("geometry.nc", "disturbances.nc", "closed_loop.nc", "integrated_report.html")}
    for name in ("vinci.nc", "vinci.fits", "drs.nc", "vis2.oifits", "drs_report.html"):
        assert f"results/cases/{case}/{name}" not in text, name
    assert "results/report/index.html" not in _planned_outputs(text)   # the all-cases report needs a pair
