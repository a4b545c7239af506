"""Every typed parameter object (a subclass of imod.config.params.ConfigParams anywhere in the package) against the
config schema, the only source of defaults:

- built from an empty slice it equals the object built from the schema defaults (keys the schema leaves without a
  default: ``from_config({})`` raises a ConfigError naming them);
- its fields are schema keys of its SECTION, every key of the section is a field or IGNORED, and no field carries a
  default of its own where the schema has one;
- an unknown key is refused with a message naming it; a NaN in a numeric field is refused naming the key.

Classes are found by importing every module of the package (pkgutil.walk_packages). A test-local subclass on the
real ``control.delay_line`` section exercises the mixin itself. Objects whose section needs values the schema does
not default are built from the shipped configs (config/config.yaml, config/test.yaml) or from EXAMPLES below.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import math
import pkgutil
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
import yaml

import imod
from imod.config import ConfigError, ConfigParams, check, schema_defaults, schema_node

ROOT = Path(__file__).resolve().parents[2]
#: example slices for sections that no shipped config holds
EXAMPLES = {"drs.calibrator": {"case": "calibrator", "uniform_disk_diameter_mas": 1.0},
            "telescopes.*.structure.fem": {"file": "data/structure/example/EX.uff", "mode_count": 40}}


@dataclasses.dataclass(frozen=True)
class LocalDelayLine(ConfigParams):
    """A test-local parameter object on a real section (exercises the mixin)."""

    SECTION: ClassVar[str] = "control.delay_line"

    piezo_frequency_hz: float
    piezo_damping: float
    carriage_bandwidth_hz: float

    def __post_init__(self):
        self.check_finite()
        check(self.piezo_damping > 0, self.SECTION, "piezo_damping", self.piezo_damping, "a number > 0")


def _subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _subclasses(sub)


def _param_classes() -> list[type]:
    for mod in pkgutil.walk_packages(imod.__path__, "imod."):
        importlib.import_module(mod.name)
    found = {c for c in _subclasses(ConfigParams) if dataclasses.is_dataclass(c) and c.SECTION
             and c.__module__.startswith("imod.")}
    return sorted(found, key=lambda c: f"{c.__module__}.{c.__qualname__}") + [LocalDelayLine]


CLASSES = _param_classes()


def _id(cls) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _fields(cls):
    return [f for f in dataclasses.fields(cls) if f.init]


def _optional(cls) -> set[str]:
    """Keys that may have no value (None) when absent: listed in ``OPTIONAL`` (e.g. imod.structure.params) or typed
    ``... | None`` (e.g. the ``case``/``file`` alternatives of imod.drs.calibration.Calibrator)."""
    typed = {f.name for f in _fields(cls) if "None" in str(f.type)}
    return set(getattr(cls, "OPTIONAL", ())) | typed


def _has_own_default(f) -> bool:
    return f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


def _same(a: Any, b: Any) -> bool:
    """Field-by-field equality (numpy arrays, nested parameter objects and containers included)."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b) and not isinstance(a, type):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _config_slice(cfg: dict, section: str):
    """The slice of ``cfg`` at a dotted section (``*``: the first entry that has the rest), or None."""
    parts = section.split(".")
    node = cfg
    for i, part in enumerate(parts):
        if not isinstance(node, dict):
            return None
        if part == "*":
            for value in node.values():
                found = _config_slice(value, ".".join(parts[i + 1:])) if i + 1 < len(parts) else value
                if found is not None:
                    return found
            return None
        node = node.get(part)
    return node


def _example(cls) -> dict:
    """A slice from which ``cls`` builds: {} if the schema defaults make a valid object, else a config's slice."""
    if not _missing(cls):
        try:
            cls.from_config({})
            return {}
        except ConfigError:
            pass
    if cls.SECTION in EXAMPLES:
        return copy.deepcopy(EXAMPLES[cls.SECTION])
    for name in ("config.yaml", "test.yaml"):
        cfg = yaml.safe_load((ROOT / "config" / name).read_text())
        found = _config_slice(cfg, cls.SECTION)
        if isinstance(found, dict):
            return copy.deepcopy(found)
    raise AssertionError(f"{_id(cls)}: no config holds section {cls.SECTION!r}: add an example slice to EXAMPLES")


def _missing(cls) -> list[str]:
    """Fields with neither a schema default, nor a default of their own, nor an OPTIONAL 'no value'."""
    defaults = schema_defaults(cls.SECTION)
    return [f.name for f in _fields(cls) if f.name not in defaults and not _has_own_default(f)
            and f.name not in _optional(cls)]


def test_the_package_has_parameter_objects():
    assert len(CLASSES) > 5, [_id(c) for c in CLASSES]
    assert {"control.delay_line", "drs"} <= {c.SECTION for c in CLASSES}


@pytest.mark.parametrize("cls", CLASSES, ids=_id)
def test_empty_slice_gives_the_schema_defaults(cls):
    defaults = schema_defaults(cls.SECTION)
    missing = _missing(cls)
    if missing:
        with pytest.raises(ConfigError) as err:
            cls.from_config({})
        assert all(k in str(err.value) for k in missing), (missing, str(err.value))
        return
    values = {f.name: defaults[f.name] for f in _fields(cls) if f.name in defaults}
    values.update({k: None for k in _optional(cls) if k not in defaults})
    try:
        expected = cls(**values)
    except ConfigError as exc:            # the defaults alone are not a valid object: the same refusal
        with pytest.raises(ConfigError) as err:
            cls.from_config({})
        assert str(err.value) == str(exc)
        return
    assert _same(cls.from_config({}), expected)
    assert _same(cls.from_config(None), expected)


@pytest.mark.parametrize("cls", CLASSES, ids=_id)
def test_fields_are_the_schema_keys_of_the_section(cls):
    node = schema_node(cls.SECTION)
    keys = set(node.get("properties", {}))
    names = {f.name for f in _fields(cls)}
    assert names <= keys, f"{_id(cls)}: fields {sorted(names - keys)} are not keys of {cls.SECTION!r}"
    assert set(cls.IGNORED) <= keys, f"{_id(cls)}: IGNORED {sorted(set(cls.IGNORED) - keys)} not schema keys"
    assert keys <= names | set(cls.IGNORED), f"{_id(cls)}: schema keys {sorted(keys - names - set(cls.IGNORED))} " \
                                             "neither fields nor IGNORED"
    defaults = schema_defaults(cls.SECTION)
    own = sorted(f.name for f in _fields(cls) if f.name in defaults and _has_own_default(f))
    assert not own, f"{_id(cls)}: fields {own} carry a default of their own beside the schema's"


@pytest.mark.parametrize("cls", CLASSES, ids=_id)
def test_unknown_key_is_refused_naming_it(cls):
    with pytest.raises(ConfigError, match="no_such_key_for_the_test"):
        cls.from_config({**_example(cls), "no_such_key_for_the_test": 1.0})


@pytest.mark.parametrize("cls", CLASSES, ids=_id)
def test_nan_in_a_numeric_field_is_refused_naming_the_key(cls):
    example = _example(cls)
    obj = cls.from_config(example)
    numeric = [f.name for f in _fields(cls) if isinstance(getattr(obj, f.name), int | float)
               and not isinstance(getattr(obj, f.name), bool)]
    failures = []
    for key in numeric:
        try:
            cls.from_config({**example, key: math.nan})
        except ConfigError as exc:
            if key not in str(exc):
                failures.append(f"{key}: message does not name it: {exc}")
        else:
            failures.append(f"{key}: NaN accepted")
    assert not failures, f"{_id(cls)}:\n" + "\n".join(failures)


def test_local_object_round_trips_and_refuses_bad_values():
    dl = LocalDelayLine.from_config({"piezo_damping": 0.5})
    assert dl == LocalDelayLine(300.0, 0.5, 2.0)
    assert LocalDelayLine.from_config(dl.to_config()) == dl
    with pytest.raises(ConfigError, match=r"'control\.delay_line\.piezo_damping' = -1\.0: expected a number > 0"):
        LocalDelayLine.from_config({"piezo_damping": -1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        dl.piezo_damping = 0.1
