"""Workflow layout: rule input/params functions follow one naming rule and live beside their domain's rules;
every rule's ``code`` param is the computed digest of its own script.

The rule: a function used in a rule's ``input:`` or ``params:`` is named ``get_<what it returns>`` (as the
snakemake-workflows catalogue does, e.g. dna-seq-varlociraptor's ``get_fastp_input``) and is defined in
``workflow/rules/<domain>_functions.smk`` beside ``<domain>.smk`` (functions shared by several domains in
``common.smk``). Rule files hold no function definitions (Snakemake's linter: "Mixed rules and functions").
"""

import re
from pathlib import Path

import pytest

RULES = Path(__file__).resolve().parents[2] / "workflow" / "rules"
DEF = re.compile(r"^def (\w+)\(", re.M)
RULE = re.compile(r"^rule (\w+):\n(.*?)(?=^rule |\Z)", re.M | re.S)
SECTION = re.compile(r"^    (input|params):\n((?:        .*\n|\s*\n)*)", re.M)


def _functions():
    out = {}
    for f in RULES.glob("*.smk"):
        for name in DEF.findall(f.read_text()):
            out[name] = f.name
    return out


def _rule_files():
    return sorted(f for f in RULES.glob("*.smk") if not f.name.endswith("_functions.smk") and f.name != "common.smk")


def test_rule_files_define_no_functions():
    offenders = {f.name: DEF.findall(f.read_text()) for f in _rule_files() if DEF.findall(f.read_text())}
    assert not offenders, f"functions defined in rule files (move them to <domain>_functions.smk): {offenders}"


@pytest.mark.parametrize("rule_file", _rule_files(), ids=lambda f: f.name)
def test_input_and_params_functions_follow_the_naming_rule(rule_file):
    functions = _functions()
    domain = rule_file.name.removesuffix(".smk")
    bad = []
    for rule, body in RULE.findall(rule_file.read_text()):
        for _, section in SECTION.findall(body):
            for name in set(re.findall(r"\b([A-Za-z_]\w*)\b", section)) & set(functions):
                if name == "script_code":
                    continue
                home = functions[name]
                if not name.startswith("get_") or home not in (f"{domain}_functions.smk", "common.smk"):
                    bad.append(f"rule {rule}: {name} (defined in {home})")
    assert not bad, f"input/params functions must be get_* in {domain}_functions.smk or common.smk: {bad}"


def test_every_rule_with_a_script_passes_its_own_code_digest():
    text = {f.name: f.read_text() for f in _rule_files()}
    missing = []
    for fname, t in text.items():
        for rule, body in RULE.findall(t):
            script = re.search(r'script:\s*\n\s*"\.\./scripts/(\w+\.py)"', body)
            if script and f'code=script_code("{script.group(1)}")' not in body:
                missing.append(f"{fname}: rule {rule}")
    assert not missing, f"rules without code=script_code(<their script>): {missing}"


def test_structure_modal_input_is_the_external_fem_when_set(monkeypatch):
    """get_structure_modal_input: the parametric export of structure_fem, or with `structure.fem` the user's files
    (structure_fem then leaves the DAG); a missing file is refused at planning naming the config key."""
    from types import SimpleNamespace

    import yaml

    root = RULES.parents[1]
    cfg = yaml.safe_load((root / "config/config.yaml").read_text())
    cfg["telescopes"].update(yaml.safe_load((root / "config/fem_example.yaml").read_text())["telescopes"])
    ns = {"get_telescope_params": lambda wc: cfg["telescopes"][wc.telescope], "WorkflowError": RuntimeError}
    exec(compile((RULES / "structure_functions.smk").read_text(), "structure_functions.smk", "exec"), ns)
    monkeypatch.chdir(root)
    get = ns["get_structure_modal_input"]
    assert get(SimpleNamespace(telescope="UT")) == [f"results/telescopes/UT/structure/fem.{e}"
                                                    for e in ("K.mtx", "M.mtx", "nodes.csv", "dofs.csv", "groups.json")]
    d = "data/structure/example/"
    assert get(SimpleNamespace(telescope="EX")) == [d + "EX.uff", d + "EX.M.mtx", d + "EX.dofs.csv",
                                                    d + "EX.groups.json"]
    assert "fem" not in ns["get_structure_modal_params"](SimpleNamespace(telescope="UT"))
    assert ns["get_structure_modal_params"](SimpleNamespace(telescope="EX"))["fem"]["mode_count"] == 40
    cfg["telescopes"]["EX"]["structure"]["fem"]["file"] = d + "missing.uff"
    with pytest.raises(RuntimeError, match=r"'telescopes\.EX\.structure\.fem\.file' = '.*missing\.uff': file"):
        get(SimpleNamespace(telescope="EX"))


OUTPUT = re.compile(r"^    output:\n((?:        .*\n|\s*\n)*)", re.M)
ENTRY = re.compile(r"^        (\w+)=", re.M)


def _output_entries(body):
    """{name: text} of a rule's named outputs."""
    m = OUTPUT.search(body)
    if not m:
        return {}
    text = m.group(1)
    starts = [(e.group(1), e.start()) for e in ENTRY.finditer(text)]
    return {name: text[s:(starts[i + 1][1] if i + 1 < len(starts) else len(text))]
            for i, (name, s) in enumerate(starts)}


def test_every_figure_and_page_output_is_in_snakemakes_report():
    """Issue 16: each PNG, HTML page or figures directory a rule writes is flagged with report() (a caption from
    workflow/report/, a category), so ``snakemake --report`` holds every figure and page."""
    missing, captions = [], set()
    for f in _rule_files():
        for rule, body in RULE.findall(f.read_text()):
            for name, entry in _output_entries(body).items():
                if re.search(r'\.(png|html|svg|pdf)"|figures"', entry):
                    if not re.match(r"\[?report\(", entry.split("=", 1)[1].strip()):
                        missing.append(f"{f.name}: rule {rule}: {name}")
                    elif "category=" not in entry or "caption=" not in entry:
                        missing.append(f"{f.name}: rule {rule}: {name} (no caption or category)")
                    captions.update(re.findall(r'caption="\.\./report/([\w.]+\.rst)"', entry))
    assert not missing, f"figure/page outputs not in Snakemake's report: {missing}"
    absent = sorted(c for c in captions if not (RULES.parent / "report" / c).is_file())
    assert not absent, f"captions missing in workflow/report/: {absent}"
    assert (RULES.parent / "report" / "workflow.rst").is_file()
    assert 'report: "workflow/report/workflow.rst"' in (RULES.parents[1] / "Snakefile").read_text()


LIGHT_RULES = {"pupil_field_figure", "lom_figure", "report", "integrated_report", "validation", "drs_report",
               "night_report", "campaign_aggregate", "campaign_report"}


def test_light_rules_run_beside_snakemake():
    """Issue 16: the report, aggregate and figure rules (seconds each) are local rules, never cluster jobs."""
    local = set()
    for f in _rule_files():
        for rule, body in RULE.findall(f.read_text()):
            if re.search(r"^    localrule: True$", body, re.M):
                local.add(rule)
    assert local == LIGHT_RULES


@pytest.mark.parametrize("caption", sorted((RULES.parent / "report").glob("*.rst")), ids=lambda p: p.name)
def test_report_captions_are_valid_restructuredtext(caption):
    """Snakemake renders the captions with docutils: a stray |x| (substitution) or a broken list is a warning in
    ``snakemake --report`` and shows as an error box in the report."""
    import io

    from docutils.core import publish_doctree

    messages = io.StringIO()
    publish_doctree(caption.read_text(), settings_overrides={"warning_stream": messages, "report_level": 2})
    assert not messages.getvalue(), messages.getvalue()
