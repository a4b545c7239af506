"""The VLTI station table (``data/vlti_stations.csv``): station name -> local East/North/Up coordinates [m]."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from imod.config.schema import ConfigError

__all__ = ["REQUIRED_STATION_COLUMNS", "load_station_table", "station_staxyz_m"]

#: columns every station table must have: local East, North, Up of the station [m]
REQUIRED_STATION_COLUMNS = ("station", "E_m", "N_m", "U_m")


def load_station_table(path: str | os.PathLike) -> dict[str, dict[str, float]]:
    """Read the station table (CSV with ``#`` comment header) into {station: {E_m, N_m, U_m, ...}}.

    Parameters
    ----------
    path : str or path-like
        The CSV file (a ``station`` column, then numeric columns such as ``E_m``, ``N_m``, ``U_m``).

    Returns
    -------
    dict of str to dict of str to float
        Station name -> {column: value}; the coordinates ``E_m``, ``N_m``, ``U_m`` in [m] (local East/North/Up).

    Raises
    ------
    ConfigError
        If the file is missing, lacks a required column (:data:`REQUIRED_STATION_COLUMNS`), a row does not parse,
        or no station is found.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"station table not found: {path}")
    with path.open() as fh:
        rows = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    reader = csv.DictReader(rows)
    missing = [c for c in REQUIRED_STATION_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise ConfigError(f"{path}: missing column(s) {missing} (has {reader.fieldnames}); expected the columns "
                          f"{list(REQUIRED_STATION_COLUMNS)} (station name, local East/North/Up [m])")
    table = {}
    for i, row in enumerate(reader):
        try:
            table[row["station"].strip()] = {k: float(v) for k, v in row.items() if k != "station"}
        except (KeyError, ValueError, TypeError) as exc:
            raise ConfigError(f"{path}: bad row {i + 1}: {row} ({exc})") from exc
    if not table:
        raise ConfigError(f"{path}: no stations found")
    return table


def station_staxyz_m(stations: Sequence[str], table: Mapping[str, Mapping[str, float]], *,
                     latitude_deg: float = -24.62794830, longitude_deg: float = -70.40479659
                     ) -> list[list[float]]:
    """OIFITS ``STAXYZ`` of stations: their offsets from the array centre in the geocentric (ECEF) frame [m].

    OIFITS 2 (Duvert, Young & Hummel 2017, A&A 597, A8, Table 6) gives ``STAXYZ`` as the station coordinates
    relative to the array centre ``ARRAYX/Y/Z`` in the frame ``FRAME = 'GEOCENTRIC'`` (Earth-centred, Earth-fixed
    X, Y, Z). The station table holds local East/North/Up offsets from the array centre; they are rotated to
    ECEF with the standard ENU -> ECEF rotation at the array centre's geodetic latitude φ and east longitude λ:

        dX = -sin λ E - sin φ cos λ N + cos φ cos λ U
        dY =  cos λ E - sin φ sin λ N + cos φ sin λ U
        dZ =            cos φ N       + sin φ U

    A rotation keeps lengths, so ``|STAXYZ_j - STAXYZ_i|`` is the station table's baseline length.

    Parameters
    ----------
    stations : sequence of str
        Station names (keys of ``table``).
    table : mapping
        :func:`load_station_table` output: station -> {``E_m``, ``N_m``, ``U_m``, ...} [m].
    latitude_deg, longitude_deg : float
        Geodetic latitude and east longitude of the array centre [deg]; default the VLTI array centre of the
        station table's source (ESO VisCalc, data/vlti_stations.csv header).

    Returns
    -------
    list of list of float, shape (n_stations, 3)
        ECEF offsets (dX, dY, dZ) [m] of each station from the array centre.

    Raises
    ------
    ConfigError
        A station is not in the table.
    """
    phi, lam = math.radians(latitude_deg), math.radians(longitude_deg)
    sp, cp, sl, cl = math.sin(phi), math.cos(phi), math.sin(lam), math.cos(lam)
    out = []
    for name in stations:
        if name not in table:
            raise ConfigError(f"station {name!r} is not in the station table (stations: {sorted(table)})")
        row = table[name]
        e, n, u = float(row["E_m"]), float(row["N_m"]), float(row.get("U_m", 0.0))
        out.append([-sl * e - sp * cl * n + cp * cl * u, cl * e - sp * sl * n + cp * sl * u, cp * n + sp * u])
    return out
