"""Peak memory per stage (imod.config.resources, issue 15 "bounded memory"): the model against measured peaks,
and a config whose estimate exceeds the cap refused at planning naming the keys that drive it."""

import copy
from pathlib import Path

import pytest
import yaml

from imod.config.cases import ConfigError, resolve_cases
from imod.config.resources import MODEL, STAGE_CAP_MB, memory_problems, stage_mem_mb, stage_sizes

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())
BASE = yaml.safe_load((ROOT / "config/test.yaml").read_text())

# max_rss [MB] of Snakemake's benchmark files, run of config/test.yaml case fringe_tracking (A) and of the same
# config with vinci.n_scans 30 and atmosphere.min_series_duration_s 200 (B), one job at a time
MEASURED = {
    "A": {"disturbances": 195.8, "closed_loop": 211.6, "vinci": 128.5, "vinci_fits": 164.3, "drs": 227.4},
    "B": {"disturbances": 399.3, "closed_loop": 233.2, "vinci": 150.5, "vinci_fits": 176.5, "drs": 213.5},
}
# the default config (config/config.yaml case fringe_tracking: 5 scans, 65 s series, 96 channels, 128-point pupils),
# not used for the fit: the validation point
MEASURED_DEFAULT = {"disturbances": 205.8, "closed_loop": 213.5, "vinci": 146.8, "vinci_fits": 165.3, "drs": 221.5}


def _case(**changes):
    cfg = resolve_cases(BASE, SCHEMA, root=ROOT)["fringe_tracking"]
    cfg = copy.deepcopy(cfg)
    for dotted, value in changes.items():
        sec, key = dotted.split(".")
        cfg[sec][key] = value
    return cfg


@pytest.mark.parametrize("point, changes", [("A", {}),
                                            ("B", {"vinci.n_scans": 30, "atmosphere.min_series_duration_s": 200.0})])
def test_estimate_bounds_the_measured_peak_within_40_percent(point, changes):
    est = stage_mem_mb(_case(**changes))
    for stage, measured in MEASURED[point].items():
        assert measured <= est[stage] <= 1.4 * measured, (stage, measured, est[stage])


def test_estimate_bounds_the_measured_peak_of_the_default_config():
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    est = stage_mem_mb(resolve_cases(cfg, SCHEMA, root=ROOT)["fringe_tracking"])
    for stage, measured in MEASURED_DEFAULT.items():
        assert measured <= est[stage] <= 1.5 * measured, (stage, measured, est[stage])


def test_model_is_linear_in_the_sizes():
    a = stage_sizes(_case())
    b = stage_sizes(_case(**{"vinci.n_scans": 6}))
    assert b["vinci"] == 2 * a["vinci"] and b["drs"] == 2 * a["drs"]
    # 20 s series > the 2 * 3 scans batch: the atmosphere series does not grow, the closed loop does
    assert b["disturbances"] == a["disturbances"] and b["closed_loop"] > a["closed_loop"]
    assert set(MODEL) == set(a)


def test_shipped_configs_are_within_the_cap():
    for name in ("config.yaml", "test.yaml"):
        cfg = yaml.safe_load((ROOT / "config" / name).read_text())
        for case in resolve_cases(cfg, SCHEMA, root=ROOT).values():
            assert memory_problems(case, prefix="") == []
            if len(case["array"]["arms"]) >= 2:
                assert max(stage_mem_mb(case).values()) < 2000  # below every rule's mem_mb of 1000-2000 MB x 2


def test_config_over_the_cap_is_refused_at_planning_naming_the_keys():
    cfg = copy.deepcopy(BASE)
    cfg["vinci"]["n_scans"] = 10000
    cfg["vinci"]["frames_per_scan"] = 65536
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    msg = str(exc.value)
    assert "stage 'vinci': estimated peak memory" in msg and f"exceeds the cap of {STAGE_CAP_MB} MB" in msg
    assert "vinci.n_scans, vinci.frames_per_scan" in msg
    cfg = copy.deepcopy(BASE)
    cfg["cases"]["long"] = {"atmosphere": {"min_series_duration_s": 100000.0}, "control": {"simulation_rate_hz": 1e5}}
    cfg["cases"]["long"]["vinci"] = {"frame_rate_hz": 1e4}
    cfg["cases"]["long"]["control"]["fringe_sensor"] = {"sample_rate_hz": 1e4}
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    msg = str(exc.value)
    assert "stage 'disturbances'" in msg and "cases.long.atmosphere.min_series_duration_s" in msg


def test_cap_is_a_parameter():
    case = _case()
    assert memory_problems(case, prefix="", cap_mb=100)  # every stage is above 100 MB
    assert memory_problems(case, prefix="") == []
