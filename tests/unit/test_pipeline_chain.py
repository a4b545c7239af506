"""Campaign case chains (imod.pipeline.chain): stage scripts run in one process with stand-ins for ``snakemake``.

The facts: a stage script sees the inputs, outputs, params, log and threads of its stage rule by name and as
lists, as Snakemake's objects give them; every ``snakemake.<x>`` that the six chained stage scripts use exists
on the stand-in; stages run in order, each writes a Snakemake-format benchmark row; a failing stage stops the
chain, names itself and its log in the chain's log, and the error reaches the caller.
"""

import ast
import csv
from pathlib import Path

import pytest

from imod.io.producers import CASE_CHAIN_RULES
from imod.pipeline.chain import BENCHMARK_COLUMNS, StageJob, run_stages

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "workflow/scripts"


def test_stand_in_answers_by_name_and_as_list():
    job = StageJob("drs", {"fits": "a.fits", "calibrator": [], "fields": ["x.nc", "y.nc"]},
                   {"drs": "d.nc", "oifits": "v.oifits"}, {"drs": {"k": 1}}, "l.log", threads=2)
    assert job.input.fits == "a.fits" and job.input.calibrator == [] and list(job.input.fields) == ["x.nc", "y.nc"]
    assert list(job.output) == ["d.nc", "v.oifits"] and list(job.output.keys()) == ["drs", "oifits"]
    assert job.params.drs == {"k": 1} and job.log[0] == "l.log" and job.threads == 2
    with pytest.raises(AttributeError):
        job.input.missing  # noqa: B018


def test_stand_in_has_every_attribute_the_chained_scripts_use():
    stand_in = StageJob("x", {}, {}, {}, "l.log")
    used = set()
    for rule in CASE_CHAIN_RULES:
        tree = ast.parse((SCRIPTS / f"{rule}.py").read_text())
        used |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
                 and n.value.id == "snakemake"}
    assert used >= {"input", "output", "params", "log"}
    assert [a for a in sorted(used) if not hasattr(stand_in, a)] == []


def _script(tmp_path, name, body):
    (tmp_path / name).write_text(body)
    return name


def _step(tmp_path, rule, script, **kw):
    return {"rule": rule, "script": script, "input": kw.get("input", {}), "output": kw.get("output", {}),
            "params": kw.get("params", {}), "log": str(tmp_path / f"logs/{rule}.log"),
            "benchmark": str(tmp_path / f"benchmarks/{rule}/c.tsv")}


def test_stages_run_in_order_and_write_benchmark_rows(tmp_path):
    write = _script(tmp_path, "write.py", "open(snakemake.output.out, 'w').write(str(snakemake.params.value))\n")
    double = _script(tmp_path, "double.py", "v = int(open(snakemake.input.src).read())\n"
                                            "open(snakemake.output.out, 'w').write(str(2 * v + snakemake.threads))\n")
    a, b = str(tmp_path / "a.txt"), str(tmp_path / "b.txt")
    steps = [_step(tmp_path, "one", write, output={"out": a}, params={"value": 20}),
             _step(tmp_path, "two", double, input={"src": a}, output={"out": b})]
    done = run_stages(steps, tmp_path, threads=2, chain_log=str(tmp_path / "chain.log"))
    assert Path(b).read_text() == "42" and [d["rule"] for d in done] == ["one", "two"]
    for rule in ("one", "two"):
        with open(tmp_path / f"benchmarks/{rule}/c.tsv") as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        assert len(rows) == 1 and tuple(rows[0]) == BENCHMARK_COLUMNS
        assert 0 <= float(rows[0]["s"]) < 60 and float(rows[0]["max_rss"]) > 1
    assert (tmp_path / "chain.log").read_text().count(": done in ") == 2


def test_a_failing_stage_stops_the_chain_and_is_named(tmp_path):
    ok = _script(tmp_path, "ok.py", "open(snakemake.output.out, 'w').write('x')\n")
    bad = _script(tmp_path, "bad.py", "raise ValueError('config key x = 3: expected < 2')\n")
    never = str(tmp_path / "never.txt")
    steps = [_step(tmp_path, "one", ok, output={"out": str(tmp_path / "o.txt")}),
             _step(tmp_path, "two", bad), _step(tmp_path, "three", ok, output={"out": never})]
    with pytest.raises(ValueError, match="expected < 2"):
        run_stages(steps, tmp_path, chain_log=str(tmp_path / "chain.log"))
    text = (tmp_path / "chain.log").read_text()
    assert "stage 2/3 (two) FAILED: ValueError: config key x = 3: expected < 2" in text
    assert f"(message and traceback in {tmp_path / 'logs/two.log'})" in text
    assert not Path(never).exists() and not (tmp_path / "benchmarks/two").exists()
