"""Content manifest of a results tree: one digest per artefact, provenance left out.

Used to show that a change of code leaves the artefacts bitwise identical (a refactor, a faster path, a resumed
run after ``kill -9``): every netCDF variable's raw bytes, dtype, dimensions and attributes, every global
attribute except the provenance ones, every FITS HDU's data bytes and header cards except the date and
provenance cards, every JSON document. HTML pages and PNG figures are not compared (they embed dates and
renderer metadata).

Command line::

    python -m imod.io.manifest results/ > manifest.json
    python -m imod.io.manifest --compare before.json after.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["PROVENANCE_ATTRS", "PROVENANCE_CARDS", "artefact_digest", "compare_manifests", "manifest"]

#: netCDF global attributes that describe how, not what (package version, config slice incl. code digests)
PROVENANCE_ATTRS = frozenset({"source", "imod_version", "provenance_config", "history"})
#: FITS header cards that carry the write date or the package version
PROVENANCE_CARDS = frozenset({"DATE", "HISTORY", "CHECKSUM", "DATASUM", "HIERARCH IMOD VERSION", "IMODVER"})


def _h(obj) -> str:
    return hashlib.sha256(obj if isinstance(obj, bytes) else json.dumps(obj, sort_keys=True, default=str).encode()
                          ).hexdigest()[:20]


def _netcdf_digest(path: Path) -> dict:
    import netCDF4

    out = {}
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_maskandscale(False)
        out["attrs"] = _h({k: nc.getncattr(k) for k in nc.ncattrs() if k not in PROVENANCE_ATTRS})
        out["dims"] = {k: len(v) for k, v in nc.dimensions.items()}
        for name, v in nc.variables.items():
            data = v[...]
            arr = np.asarray(data)
            payload = arr.tobytes() if arr.dtype.kind != "O" else json.dumps(arr.tolist()).encode()
            out[f"var:{name}"] = _h(json.dumps([str(arr.dtype), list(v.dimensions),
                                                {k: str(v.getncattr(k)) for k in v.ncattrs()}]).encode() + payload)
    return out


def _fits_digest(path: Path) -> dict:
    from astropy.io import fits

    out = {}
    with fits.open(path, memmap=False) as hdul:
        for i, hdu in enumerate(hdul):
            cards = [(c.keyword, str(c.value)) for c in hdu.header.cards if c.keyword not in PROVENANCE_CARDS]
            data = b"" if hdu.data is None else np.asarray(hdu.data).tobytes()
            out[f"hdu{i}:{hdu.name}"] = _h(json.dumps(cards).encode() + data)
    return out


def artefact_digest(path: str | Path) -> dict | str | None:
    """Digest of one artefact (dict of per-part digests), or None for a file type that is not compared.

    Parameters
    ----------
    path : str or Path
        The artefact: ``.nc`` (netCDF), ``.fits``/``.oifits``/``.fit`` (FITS) or ``.json``.

    Returns
    -------
    dict or str or None
        netCDF: {``attrs``, ``dims``, ``var:<name>``: digest}; FITS: {``hdu<i>:<name>``: digest}; JSON: one
        digest of the parsed document; None for any other suffix.
    """
    path = Path(path)
    if path.suffix == ".nc":
        return _netcdf_digest(path)
    if path.suffix in (".fits", ".oifits", ".fit"):
        return _fits_digest(path)
    if path.suffix == ".json":
        return _h(json.loads(path.read_text()))
    return None


def manifest(root: str | Path) -> dict[str, dict | str]:
    """Digest of every compared artefact below ``root`` (keys: paths relative to ``root``, sorted).

    Parameters
    ----------
    root : str or Path
        The results directory; ``.snakemake``, ``logs`` and ``benchmarks`` directories are skipped.

    Returns
    -------
    dict of str to (dict or str)
        POSIX path relative to ``root`` -> :func:`artefact_digest` of that file, for the compared file types.

    Raises
    ------
    imod.io.errors.ArtefactError
        If an artefact cannot be read (named, with its producing rule and the cure).
    """
    root = Path(root)
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and ".snakemake" not in p.parts and "logs" not in p.parts and "benchmarks" not in p.parts:
            try:
                d = artefact_digest(p)
            except (OSError, ValueError, KeyError, RuntimeError, TypeError) as exc:
                from imod.io.errors import ArtefactError

                raise ArtefactError(p, f"cannot digest it ({type(exc).__name__}: {exc})") from exc
            if d is not None:
                out[p.relative_to(root).as_posix()] = d
    return out


def compare_manifests(before: dict, after: dict) -> list[str]:
    """Lines describing every difference between two manifests (empty: identical).

    Parameters
    ----------
    before : dict
        The first manifest (as from :func:`manifest`).
    after : dict
        The second manifest.

    Returns
    -------
    list of str
        ``only before: <path>``, ``only after: <path>`` and ``differs: <path>[: <parts>]`` lines.
    """
    lines = [f"only before: {k}" for k in sorted(set(before) - set(after))]
    lines += [f"only after: {k}" for k in sorted(set(after) - set(before))]
    for k in sorted(set(before) & set(after)):
        b, a = before[k], after[k]
        if b == a:
            continue
        if isinstance(b, dict) and isinstance(a, dict):
            parts = sorted(p for p in set(a) | set(b) if a.get(p) != b.get(p))
            lines.append(f"differs: {k}: {', '.join(parts)}")
        else:
            lines.append(f"differs: {k}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", help="a results directory, or two manifests with --compare")
    ap.add_argument("--compare", action="store_true", help="compare two manifest JSON files")
    args = ap.parse_args(argv)
    if args.compare:
        before, after = (json.loads(Path(p).read_text()) for p in args.paths)
        diff = compare_manifests(before, after)
        print("\n".join(diff) if diff else f"identical: {len(before)} artefacts")
        return 1 if diff else 0
    json.dump(manifest(args.paths[0]), sys.stdout, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
