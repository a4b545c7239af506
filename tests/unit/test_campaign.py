"""Campaign expansion (imod.campaign.expansion): naming, stability under added values, validation errors;
campaign aggregates (imod.campaign.aggregate): replicate statistics, seeing conversion, two-regime fit."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from imod.campaign.aggregate import aggregate, runtime_table, seeing_arcsec, two_regime_fit
from imod.campaign.expansion import expand_campaign, load_campaign, value_token
from imod.config.cases import ConfigError, load_yaml

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())
BASE = load_yaml(ROOT / "config/test.yaml")


def camp(**spec):
    cfg = copy.deepcopy(BASE)
    cfg["campaign"] = {"name": "t", **spec}
    return expand_campaign(cfg, SCHEMA, root=ROOT)


def test_grid_is_cartesian_product_with_readable_names():
    c = camp(grid={"atmosphere.r0_m": [0.7, 1.1], "atmosphere.wind_speed_m_s": [5.0, 10.0, 20.0]},
             labels={"atmosphere.r0_m": "r0"})
    assert len(c.resolved) == 6
    assert "t__r0_0p7__wind_speed_m_s_20p0" in c.resolved
    cfg = c.resolved["t__r0_0p7__wind_speed_m_s_20p0"]
    assert cfg["atmosphere"]["r0_m"] == 0.7 and cfg["atmosphere"]["wind_speed_m_s"] == 20.0
    # untouched keys come from the base, and the base's own cases are replaced
    assert cfg["vinci"]["n_scans"] == BASE["vinci"]["n_scans"]
    assert not any(n in c.resolved for n in BASE["cases"])


def test_zipped_axis_moves_keys_together_and_list_crosses_grid():
    c = camp(grid={"mag": {"source.magnitude_k": [0.0, 3.0], "source.magnitude_h": [0.5, 3.5]}},
             list=[{"name": "ft", "control.fringe_tracking": True}, {"name": "noft", "control.fringe_tracking": False}])
    assert sorted(c.resolved) == ["t__ft__mag_0p0", "t__ft__mag_3p0", "t__noft__mag_0p0", "t__noft__mag_3p0"]
    r = c.resolved["t__noft__mag_3p0"]
    assert (r["source"]["magnitude_k"], r["source"]["magnitude_h"], r["control"]["fringe_tracking"]) == (3.0, 3.5,
                                                                                                         False)


def test_replicates_offset_every_seed_and_share_the_condition():
    c = camp(grid={"atmosphere.r0_m": [1.1]}, replicates=3)
    names = sorted(c.resolved)
    assert names == [f"t__r0_m_1p1__rep{r}" for r in range(3)]
    for r, n in enumerate(names):
        for sec in ("atmosphere", "control", "vinci"):
            assert c.resolved[n][sec]["seed"] == BASE[sec]["seed"] + r
        assert c.condition[n] == "t__r0_m_1p1" and c.replicate[n] == r
    assert c.resolved[names[0]]["drs"]["seed"] == c.resolved[names[2]]["drs"]["seed"]  # not a seed_key


def test_adding_a_value_keeps_every_existing_name_and_config():
    a = camp(grid={"atmosphere.r0_m": [0.7, 1.1], "source.magnitude_k": [0.0, 2.0]})
    b = camp(grid={"atmosphere.r0_m": [0.9, 0.7, 1.1], "source.magnitude_k": [0.0, 2.0]})  # inserted first
    assert set(a.resolved) < set(b.resolved)
    assert len(set(b.resolved) - set(a.resolved)) == 2
    for n in a.resolved:
        assert a.resolved[n] == b.resolved[n]


def test_key_order_does_not_change_names_or_configs():
    a = camp(grid={"atmosphere.r0_m": [0.7], "source.magnitude_k": [0.0]})
    b = camp(grid={"source.magnitude_k": [0.0], "atmosphere.r0_m": [0.7]})
    assert [a.resolved[n] for n in a.resolved] == [b.resolved[n] for n in b.resolved]


def test_long_names_are_cut_and_hashed_stably():
    grid = {"atmosphere.wind_azimuth_deg": [12.3456789], "atmosphere.wind_speed_m_s": [11.123456789],
            "atmosphere.min_series_duration_s": [20.123456789]}
    a = camp(grid=grid, max_name_length=40)
    b = camp(grid=grid, max_name_length=40)
    (name,) = a.resolved
    assert len(name) <= 40 and name == next(iter(b.resolved))
    assert len(name.rsplit("__", 1)[1]) == 10


def test_value_tokens_are_distinct_and_name_safe():
    toks = [value_token(v) for v in (-1.39, 1.39, 2.2e-6, 0.1, 1, 1.0, True, False, None, "a b", [1, 2])]
    assert len(set(toks)) == len(toks)
    assert all(t.replace("_", "").isalnum() for t in toks)
    assert value_token(-1.39) == "m1p39" and value_token(2.2e-6) == "2p2em06"


@pytest.mark.parametrize("spec,expect", [
    ({"grid": {"atmosphere.r0": [1.0]}}, "unknown config key 'atmosphere.r0'"),
    ({"grid": {"atmosphere.r0_m": [-1.0]}}, "atmosphere.r0_m' = -1.0"),
    ({"grid": {"atmosphere.r0_m": []}}, "campaign.grid.atmosphere.r0_m: empty list"),
    ({"grid": {}}, "empty grid"),
    ({}, "empty grid"),
    ({"grid": {"atmosphere.r0_m": [1.0, 1.0]}}, "duplicate case name 't__r0_m_1p0'"),
    ({"list": [{"name": "a", "atmosphere.r0_m": 1.0}, {"name": "a", "atmosphere.r0_m": 0.9}]},
     "duplicate case name 't__a'"),
    ({"grid": {"telescopes.SID.pupil_grid_points": [32, 64]}}, "telescope-level artefacts are shared"),
    ({"grid": {"m": {"source.magnitude_k": [1, 2], "source.magnitude_h": [1]}}}, "equal length"),
    ({"grid": {"cases.x": [1]}}, "cannot sweep the 'cases' section"),
    ({"grid": {"atmosphere.seed": [1, 2]}, "replicates": 2}, "both swept and replicate seeds"),
    ({"grid": {"atmosphere.r0_m": [1.0]}, "colour": 1}, "unknown key(s) ['colour']"),
    ({"grid": {"atmosphere.r0_m": [1.0]}, "replicates": 0}, "campaign.replicates"),
])
def test_bad_campaign_is_refused_with_a_message_naming_it(spec, expect):
    with pytest.raises(ConfigError) as exc:
        camp(**spec)
    assert expect in str(exc.value)


def test_base_file_and_the_shipped_example():
    c = load_campaign(ROOT / "config/campaigns/example.yaml", SCHEMA, root=ROOT)
    assert c.name == "example" and len(c.resolved) == 8
    for cfg in c.resolved.values():  # base: config/test.yaml, not config/config.yaml
        assert cfg["vinci"]["n_scans"] == BASE["vinci"]["n_scans"] and set(cfg["telescopes"]) == {"SID"}
        assert cfg["source"]["magnitude_k"] == cfg["source"]["magnitude_h"]
    big = load_campaign(ROOT / "config/campaigns/magnitude_seeing.yaml", SCHEMA, root=ROOT)
    assert len(big.resolved) == 6 * 4 * 5 and len(set(big.condition.values())) == 24
    with pytest.raises(ConfigError, match="campaign.base"):
        camp(base="config/nope.yaml", grid={"atmosphere.r0_m": [1.0]})


def test_seeing_conversion():
    # the paper's r0 = 1.1 m at 2.2 um is 0.55" at 0.5 um (paper Sect. 3.3)
    assert seeing_arcsec(1.1, 2.2e-6) == pytest.approx(0.55, abs=0.01)
    assert seeing_arcsec(0.1, 5e-7) == pytest.approx(0.98 * 5e-7 / 0.1 * 180 / math.pi * 3600, rel=1e-12)


def test_two_regime_fit_recovers_floor_and_noise():
    m = np.array([-1.0, 1.0, 3.0, 5.0, 6.0])
    floor, noise = 40e-9, 2e-9
    s = np.sqrt(floor**2 + noise**2 * 10 ** (0.4 * m))
    f, n = two_regime_fit(m, s)
    assert f == pytest.approx(floor, rel=1e-6) and n == pytest.approx(noise, rel=1e-6)
    assert all(math.isnan(x) for x in two_regime_fit(np.array([1.0, 1.0]), np.array([1e-8, 2e-8])))


def test_aggregate_replicate_statistics():
    table, metrics = {}, {}
    for r, opd in enumerate([1e-7, 3e-7]):
        for cond, mag in (("a", 0.0), ("b", 4.0)):
            name = f"{cond}{r}"
            table[name] = {"condition": cond, "replicate": r, "assignment": {}, "magnitude": mag, "r0_m": 1.1,
                           "r0_wavelength_m": 2.2e-6, "fringe_tracking": True}
            metrics[name] = {"residual_opd_rms": opd * (1 + mag), "vis2": 0.5, "vis2_err": 0.01,
                             "rejected_fraction": r / 3, "coupling_efficiency": 0.6}
    ds = aggregate(metrics, table)
    assert list(ds["condition"].values) == ["a", "b"]
    np.testing.assert_allclose(ds["residual_opd_rms_mean"].values, [2e-7, 10e-7], rtol=1e-12)
    np.testing.assert_allclose(ds["residual_opd_rms_std"].values, [np.std([1, 3], ddof=1) * 1e-7,
                                                                   np.std([5, 15], ddof=1) * 1e-7], rtol=1e-12)
    np.testing.assert_allclose(ds["rejected_fraction_mean"].values, [1 / 6, 1 / 6])
    assert list(ds["n_replicates"].values) == [2, 2]
    assert ds["condition_seeing"].values[0] == pytest.approx(0.55, abs=0.01)
    for v in ds.data_vars.values():
        if v.dtype.kind in "fiu":
            assert {"units", "long_name"} <= set(v.attrs), v.name


def test_runtime_table(tmp_path):
    hdr = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    for rule, secs in (("vinci", [1.0, 3.0]), ("drs", [0.5])):
        for i, s in enumerate(secs):
            p = tmp_path / rule / f"c{i}.tsv"
            p.parent.mkdir(exist_ok=True)
            p.write_text(hdr + f"{s}\t0:00:0{int(s)}\t{100 + i}\t1\t1\t1\t1\t1\t1\t{s}\n")
    rows = runtime_table([str(p) for p in tmp_path.rglob("*.tsv")] + [str(tmp_path / "missing.tsv")])
    assert [r["rule"] for r in rows] == ["vinci", "drs"]
    assert rows[0]["jobs"] == 2 and rows[0]["total_s"] == 4.0 and rows[0]["mean_s"] == 2.0
    assert rows[0]["max_s"] == 3.0 and rows[0]["max_rss_mb"] == 101.0


# ------------------------------------------------------------------------------- size cap (issue 15)
def test_campaign_larger_than_the_cap_is_refused_before_expanding():
    # 10^6 cases: refused from the axis lengths alone (expanding them would take hours and gigabytes)
    grid = {"source.magnitude_k": [round(0.001 * i, 3) for i in range(1000)],
            "atmosphere.r0_m": [round(0.5 + 0.001 * i, 3) for i in range(1000)]}
    with pytest.raises(ConfigError) as exc:
        camp(grid=grid)
    msg = str(exc.value)
    assert "1000000 cases (magnitude_k 1000 x r0_m 1000 x replicates 1)" in msg
    assert "'campaign.max_cases' = 2000" in msg and "set campaign.max_cases explicitly" in msg
    with pytest.raises(ConfigError) as exc:
        camp(grid=grid, max_cases=1_000_000)
    assert "'campaign.max_cases' = 1000000: expected a value <= 100000" in str(exc.value)


def test_cap_counts_list_entries_and_replicates_and_the_override_raises_it():
    spec = {"grid": {"atmosphere.r0_m": [0.7, 0.9, 1.1]}, "replicates": 2,
            "list": [{"name": "ft", "control.fringe_tracking": True},
                     {"name": "noft", "control.fringe_tracking": False}]}
    with pytest.raises(ConfigError) as exc:
        camp(max_cases=11, **spec)
    assert "12 cases (r0_m 3 x list 2 x replicates 2)" in str(exc.value) and "= 11" in str(exc.value)
    assert len(camp(max_cases=12, **spec).resolved) == 12


def test_per_section_resolution_equals_whole_config_validation():
    # resolve_cases validates only the sections a case touches and shares the others: the same configs as
    # validating every merged case as a whole
    from imod.campaign.expansion import nested
    from imod.config.cases import canonical, deep_merge, validate

    c = camp(grid={"atmosphere.r0_m": [0.7, 1.1], "vinci.n_scans": [2, 3]}, replicates=2,
             list=[{"name": "a", "control.fringe_tracking": True, "control.tiptilt.gain": 0.2}])
    case_schema = copy.deepcopy(SCHEMA)
    case_schema["required"] = [k for k in SCHEMA["required"] if k != "cases"]
    del case_schema["properties"]["cases"]
    base = validate({**c.config, "cases": {"x": {}}}, SCHEMA)
    base = {k: v for k, v in base.items() if k != "cases"}
    for name, assign in c.assignments.items():
        whole = canonical(validate(deep_merge(base, nested(assign)), case_schema, prefix=f"cases.{name}"))
        assert c.resolved[name] == whole
