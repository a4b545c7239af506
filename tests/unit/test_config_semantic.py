"""Semantic constraints refused at planning, each message naming the key, the value and the expectation (issue 15:
"nothing silently wrong": equal beams, invalid dates, huge seeds, FITS-unsafe names, bad bands crashed a job or
wrote a wrong artefact, with a traceback naming no config key)."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from imod.config.cases import ConfigError, resolve_cases
from imod.config.checks import OBJECT_MAX_CHARS, date_problem, fits_string_problem

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = yaml.safe_load((ROOT / "workflow/schemas/config.schema.yaml").read_text())
BASE = yaml.safe_load((ROOT / "config/test.yaml").read_text())


def _set(cfg, dotted, value):
    node = cfg
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def _refused(changes, *, case=None):
    cfg = copy.deepcopy(BASE)
    for key, value in changes.items():
        if case is None:
            _set(cfg, key, value)
        else:
            _set(cfg["cases"].setdefault(case, {}), key, value)
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    return str(exc.value)


# (changes, substrings every one of which the message must hold)
BAD = [
    ({"vinci.beam1_arm": 1, "vinci.beam2_arm": 1},
     ["'vinci.beam1_arm' = 1", "'vinci.beam2_arm' = 1", "two different arms"]),
    ({"vinci.modulation_arm": 1, "vinci.beam1_arm": 0, "vinci.beam2_arm": 0},
     ["'vinci.beam1_arm' = 0", "different arms"]),
    ({"vinci.beam2_arm": 5}, ["'vinci.beam2_arm' = 5", "must be < number of arms"]),
    ({"observation.date_obs": "2001-13-45T00:00:00"}, ["'observation.date_obs' = '2001-13-45T00:00:00'",
                                                        "not a calendar date"]),
    ({"observation.date_obs": "2001-02-29T00:00:00"}, ["'observation.date_obs'", "day is out of range"]),
    ({"observation.date_obs": "2001-03-17T24:00:00"}, ["'observation.date_obs'", "not a calendar date"]),
    ({"observation.date_obs": "2001-03-17T00:30:60"}, ["'observation.date_obs'", "leap second"]),
    ({"observation.date_obs": "1960-01-01T00:00:00"}, ["'observation.date_obs' = '1960-01-01T00:00:00'", "1973-01-02",
                                                        "IERS"]),
    ({"observation.date_obs": "2150-01-01T00:00:00"}, ["'observation.date_obs'", "before 2100-01-01"]),
    ({"observation.date_obs": "2001-03-17 00:30:00"}, ["'observation.date_obs'", "matching the pattern"]),
    ({"atmosphere.seed": 2**80}, ["'atmosphere.seed' = 1208925819614629174706176", "<= 4294967295"]),
    ({"vinci.seed": 2**32}, ["'vinci.seed' = 4294967296", "<= 4294967295"]),
    ({"control.seed": -1}, ["'control.seed' = -1", ">= 0"]),
    ({"drs.seed": 2**64}, ["'drs.seed'", "<= 4294967295"]),
    ({"wind.seed": 2**33}, ["'wind.seed'", "<= 4294967295"]),
    ({"source.name": "x" * 61}, ["'source.name'", "at most this many characters: 35"]),
    ({"source.name": "x" * 36}, ["'source.name'", "at most this many characters: 35"]),
    ({"source.name": "Sirius's companion's 'B' star ok"}, ["'source.name'", "a quote counts twice"]),
    ({"source.name": "Alpha Cen é"}, ["'source.name' = 'Alpha Cen é'", "printable ASCII"]),
    ({"source.name": "Sirius "}, ["'source.name' = 'Sirius '", "no leading or trailing blank"]),
    ({"source.name": ""}, ["'source.name' = ''", "at least this many characters: 1"]),
    ({"source.name": "tab\there"}, ["'source.name'", "printable ASCII"]),
    ({"drs.band_min_m": 2.5e-6}, ["'drs.band_min_m' = 2.5e-06", "below drs.band_max_m"]),
    ({"drs.wavelength_m": 1.6e-6}, ["'drs.wavelength_m' = 1.6e-06", "inside the DRS band"]),
    ({"control.fringe_sensor.bandwidth_m": 4.0e-6}, ["'control.fringe_sensor.bandwidth_m' = 4e-06",
                                                     "below twice control.fringe_sensor.wavelength_m"]),
    ({"control.tiptilt.bandwidth_m": 1.2e-6}, ["'control.tiptilt.bandwidth_m'", "short band edge"]),
    ({"vinci.scan_opd_peak_to_valley_m": 1.0e-3}, ["'vinci.scan_opd_peak_to_valley_m' = 0.001",
                                                   "'vinci.frames_per_scan'", "alias"]),
    ({"vinci.band_min_m": 2.4e-6}, ["'vinci.band_min_m'", "must be below vinci.band_max_m"]),
    ({"vinci.frame_rate_hz": 3000.0}, ["'vinci.frame_rate_hz' = 3000.0", "must divide control.simulation_rate_hz"]),
    ({"source.magnitude_k": math.nan}, ["'source.magnitude_k' = nan", "finite"]),
    ({"vinci.throughput": math.nan}, ["'vinci.throughput' = nan", "finite"]),
]


@pytest.mark.parametrize("changes, expected", BAD, ids=[",".join(c) for c, _ in BAD])
def test_bad_base_value_refused_with_key_value_and_expectation(changes, expected):
    msg = _refused(changes)
    for text in expected:
        assert text in msg, (text, msg)


def test_bad_value_in_a_case_names_the_case():
    msg = _refused({"vinci.beam2_arm": 0}, case="fringe_tracking")
    assert "'cases.fringe_tracking.vinci.beam1_arm' = 0" in msg and "'cases.fringe_tracking.vinci.beam2_arm' = 0" in msg
    msg = _refused({"observation.date_obs": "2001-02-30T00:00:00"}, case="fringe_tracking")
    assert "'cases.fringe_tracking.observation.date_obs' = '2001-02-30T00:00:00'" in msg
    msg = _refused({"atmosphere.seed": 2**80}, case="no_fringe_tracking")
    assert "'cases.no_fringe_tracking.atmosphere.seed' = 1208925819614629174706176" in msg


def test_modulation_arm_outside_the_pair_is_refused():
    cfg = copy.deepcopy(BASE)
    cfg["array"]["arms"].append({"station": "K0", "telescope": cfg["array"]["arms"][0]["telescope"]})
    cfg["vinci"]["modulation_arm"] = 2
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    msg = str(exc.value)
    assert "'vinci.modulation_arm' = 2" in msg and "one of the beam arms" in msg


def test_case_name_with_a_space_says_which_characters_are_allowed():
    cfg = copy.deepcopy(BASE)
    cfg["cases"]["my case"] = {}
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    msg = str(exc.value)
    assert "config key 'cases': the name 'my case' is not allowed" in msg
    assert "letters A-Z a-z, digits 0-9 and '_' only" in msg and "wildcard" in msg


def test_telescope_name_too_long_for_the_fits_tel_name_column():
    cfg = copy.deepcopy(BASE)
    t = cfg["array"]["arms"][0]["telescope"]
    cfg["telescopes"]["Siderostat_long"] = cfg["telescopes"][t]
    cfg["array"]["arms"][0]["telescope"] = "Siderostat_long"
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    msg = str(exc.value)
    assert "'array.arms[0].telescope' = 'Siderostat_long'" in msg and "at most 16 characters" in msg
    assert "TEL_NAME" in msg


def test_telescope_name_with_a_dash_is_refused_as_a_wildcard():
    cfg = copy.deepcopy(BASE)
    t = cfg["array"]["arms"][0]["telescope"]
    cfg["telescopes"]["SID-1"] = cfg["telescopes"][t]
    with pytest.raises(ConfigError) as exc:
        resolve_cases(cfg, SCHEMA, root=ROOT)
    assert "config key 'telescopes': the name 'SID-1' is not allowed" in str(exc.value)


def test_limits_accept_what_the_writers_accept():
    # the longest accepted name and the edge dates pass
    cfg = copy.deepcopy(BASE)
    cfg["source"]["name"] = "N" * OBJECT_MAX_CHARS
    cfg["observation"]["date_obs"] = "1973-01-02T00:00:00"
    cfg["atmosphere"]["seed"] = 2**32 - 1
    assert set(resolve_cases(cfg, SCHEMA, root=ROOT)) == set(BASE["cases"])
    assert date_problem("2099-12-31T23:59:59.999") is None
    assert date_problem("2016-12-31T23:59:60") is None  # a real leap second
    assert "leap second" in date_problem("2016-12-30T23:59:60")
    assert fits_string_problem("a'", 3) is None and "a quote counts twice" in fits_string_problem("a''", 3)


def test_object_limit_is_the_one_the_fits_writer_holds(tmp_path):
    # build the raw file's primary header as imod.vinci.fits does and write it with its verification settings
    import warnings

    from astropy.io import fits

    from imod.vinci.fits import build_primary_header

    header = {"DATE-OBS": "2003-01-01T00:00:00.000", "MJD-OBS": 52640.0, "RA": 10.0, "DEC": -10.0,
              "STATION1": "E0", "STATION2": "G1", "PBL12_START": 1.0, "PBL12_END": 1.0, "PBLA12_START": 1.0,
              "PBLA12_END": 1.0, "FT_STATUS": "ON", "FRAME_RATE_HZ": 1.0, "SCAN_SPEED_M_S": 1.0,
              "SCAN_LENGTH_M": 1.0, "NSCANS": 1, "FRAMES_PER_SCAN": 1, "T1NAME": "SID_E0", "T2NAME": "SID_G1"}

    def writes(name):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", fits.verify.VerifyWarning)
                fits.HDUList([fits.PrimaryHDU(header=build_primary_header({**header, "OBJECT": name}))]).writeto(
                    tmp_path / "h.fits", overwrite=True, checksum=False, output_verify="exception")
            return True
        except Exception:
            return False

    assert all(writes("x" * n) for n in range(1, OBJECT_MAX_CHARS + 1))
    assert not writes("x" * (OBJECT_MAX_CHARS + 1))
    assert writes("'" * 17) and not writes("'" * 18)  # a quote counts twice: 34 and 36 characters


def test_the_tel_name_column_cuts_silently():
    # why TEL_NAME is checked: astropy cuts a longer string in a 16A column without a warning
    from astropy.io import fits

    hdu = fits.BinTableHDU.from_columns([fits.Column("TEL_NAME", "16A", array=np.array(["x" * 20]))])
    assert hdu.data["TEL_NAME"][0] == "x" * 16


def test_duplicated_yaml_key_refused_with_both_lines(tmp_path):
    from imod.config.schema import load_yaml

    p = tmp_path / "dup.yaml"
    p.write_text("atmosphere:\n  r0_m: 1.1\n  r0_m: 0.3\n")
    with pytest.raises(ConfigError, match=r"(?s)dup\.yaml.*duplicate key 'r0_m' \(first given on line 2\)"):
        load_yaml(p)


def test_config_top_level_list_refused(tmp_path):
    from imod.config.schema import load_yaml

    p = tmp_path / "list.yaml"
    p.write_text("- atmosphere\n- control\n")
    with pytest.raises(ConfigError, match=r"list\.yaml: the top level must be a mapping .* got list"):
        load_yaml(p)


def test_station_table_missing_column_named(tmp_path):
    from imod.config.stations import load_station_table

    p = tmp_path / "stations.csv"
    p.write_text("# header\nstation,N_m,U_m\nU1,1.0,0.0\n")
    with pytest.raises(ConfigError, match=r"stations\.csv: missing column\(s\) \['E_m'\]"):
        load_station_table(p)
