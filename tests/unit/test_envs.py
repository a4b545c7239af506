"""Software environments stay one environment: the conda file of the rules (workflow/envs/imod.yaml) and the
container image (Dockerfile) hold exactly the pins of environment.txt (the tested pip installation) on the same
Python, and every rule that runs code names that conda file while the Snakefile names the container.

No conda channel or container registry is reachable from the project's machines, so neither file is built here;
this test is what keeps them from drifting."""

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
ENV_FILE = ROOT / "workflow" / "envs" / "imod.yaml"
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+)$")


def _environment_txt():
    """(pins, other requirement lines) of environment.txt, comments stripped."""
    pins, other = {}, []
    for line in (ROOT / "environment.txt").read_text().splitlines():
        req = line.split("#", 1)[0].strip()
        if not req:
            continue
        m = PIN.match(req)
        if m:
            pins[m.group(1).lower()] = m.group(2)
        else:
            other.append(req)
    return pins, other


def _conda_env():
    env = yaml.safe_load(ENV_FILE.read_text())
    deps = env["dependencies"]
    pip = next(d["pip"] for d in deps if isinstance(d, dict) and "pip" in d)
    return env, [d for d in deps if isinstance(d, str)], pip


def test_environment_txt_pins_every_package_exactly():
    pins, other = _environment_txt()
    assert len(pins) >= 10
    assert other == ["-e ."], f"environment.txt lines that are not name==version pins: {other}"


def test_conda_env_holds_exactly_the_pins_of_environment_txt():
    pins, _ = _environment_txt()
    env, conda_deps, pip = _conda_env()
    assert "conda-forge" in env["channels"]
    assert "pip" in conda_deps
    env_pins = {}
    for req in pip:
        m = PIN.match(req)
        if m:
            env_pins[m.group(1).lower()] = m.group(2)
    assert env_pins == pins, {k: (pins.get(k), env_pins.get(k)) for k in set(pins) | set(env_pins)
                              if pins.get(k) != env_pins.get(k)}
    # the project library from this checkout (the env file's directory is workflow/envs)
    assert [r for r in pip if not PIN.match(r)] == ["-e ../.."]
    assert (ENV_FILE.parent / "../../pyproject.toml").resolve().is_file()


def test_conda_env_and_dockerfile_use_the_python_of_environment_txt():
    _, conda_deps, _ = _conda_env()
    python = [d for d in conda_deps if d.startswith("python")]
    assert python == ["python=3.11"]
    header = (ROOT / "environment.txt").read_text()
    assert "Python 3.11" in header
    docker = (ROOT / "Dockerfile").read_text()
    base = re.findall(r"^FROM\s+(\S+)", docker, re.M)
    assert base == ["python:3.11-slim"]


def test_dockerfile_installs_environment_txt_and_the_library_sources():
    docker = (ROOT / "Dockerfile").read_text()
    copies = " ".join(re.findall(r"^COPY\s+(.+)$", docker, re.M))
    for needed in ("environment.txt", "pyproject.toml", "README.md", "workflow/"):
        assert needed in copies, needed
    run = " ".join(re.findall(r"^RUN\s+(.+)$", docker, re.M))
    assert "pip install -r environment.txt" in run and "pip check" in run
    # nothing installed beside environment.txt (its pins are the image's)
    assert run.count("pip install") == 1


def test_every_rule_with_code_names_the_conda_env_and_the_snakefile_a_container():
    rule = re.compile(r"^rule (\w+):\n(.*?)(?=^rule |\Z)", re.M | re.S)
    missing = []
    for f in sorted((ROOT / "workflow" / "rules").glob("*.smk")):
        for name, body in rule.findall(f.read_text()):
            if re.search(r"^    (script|shell|run|notebook|wrapper):", body, re.M):
                if not re.search(r'^    conda:\n        "\.\./envs/imod\.yaml"$', body, re.M):
                    missing.append(f"{f.name}: rule {name}")
    assert not missing, f"rules without conda: ../envs/imod.yaml: {missing}"
    snakefile = (ROOT / "Snakefile").read_text()
    assert re.search(r'^container: "vlti-imod\.sif"$', snakefile, re.M)
    assert "vlti-imod.sif" in (ROOT / "Dockerfile").read_text()
