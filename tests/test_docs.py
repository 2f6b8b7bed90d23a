"""docs/results.md and docs/performance.md are what `msdem docs` renders from the committed JSON:
a changed number in a source changes the doc, a typed-in decimal in a template is refused, and the
committed docs equal the generator's output (so they cannot go stale silently)."""

import json
import shlex
import shutil
from pathlib import Path

import pytest

from msdem.errors import InputError
from msdem.report import docs

ROOT = Path(__file__).resolve().parents[1]


def test_committed_docs_equal_the_generator_output():
    stale = docs.stale_docs(ROOT)
    assert not stale, f"run `msdem docs`: {[str(p.relative_to(ROOT)) for p in stale]} differ from their sources"


def test_every_template_source_is_committed():
    """A doc may quote only files in the repository (results/ is not committed)."""
    for name, rel in docs.SOURCES.items():
        assert (ROOT / rel).is_file(), f"source {name}: {rel} is missing"
        assert not rel.startswith("results/"), f"source {name}: {rel} is not committed"


def _copy_repo_sources(tmp_path):
    for rel in list(docs.SOURCES.values()) + [f"docs/templates/{n}.md.in" for n in docs.DOCS]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)


def test_a_changed_source_number_changes_the_doc(tmp_path):
    _copy_repo_sources(tmp_path)
    before = docs.rendered_docs(tmp_path)[tmp_path / "docs" / "results.md"]
    assert "| B (GPa) | 97.47 |" in before  # the paper set's B from docs/data/paper_table2_properties.json
    path = tmp_path / docs.SOURCES["paper_properties"]
    data = json.loads(path.read_text())
    data["B"] = 123.456
    path.write_text(json.dumps(data))
    after = docs.rendered_docs(tmp_path)[tmp_path / "docs" / "results.md"]
    assert "| B (GPa) | 123.46 |" in after and "97.47" not in after


def test_stale_doc_is_reported(tmp_path):
    _copy_repo_sources(tmp_path)
    for path, text in docs.rendered_docs(tmp_path).items():
        path.write_text(text)
    assert docs.stale_docs(tmp_path) == []
    (tmp_path / "docs" / "performance.md").write_text("edited by hand\n")
    assert docs.stale_docs(tmp_path) == [tmp_path / "docs" / "performance.md"]


@pytest.mark.parametrize("line", ["E is 166.93 GPa", "loss 5.7e-25", "drift −1.8e-6 here", "a 1e-4 tolerance"])
def test_typed_in_number_in_a_template_is_refused(line):
    with pytest.raises(InputError, match="typed in"):
        docs.render(f"ok line\n{line}\n", {}, "t.md.in")


def test_numbers_that_are_not_measurements_pass():
    text = "Table 2, eq. 13, Fig. 2, 4×4×4 cells, `bench 2.0.1`, `1e-6` in code, config/ci.yaml\n"
    assert docs.render(text, {}, "t.md.in") == text


def test_placeholders_fill_and_fail_by_name():
    src = {"baseline": {"values": {"hill.nu": 0.2229411, "neg": -4.63}, "runs": [{"s": 1.5}]}}
    text = "ν {{ baseline:values/hill.nu | .3f }}, {{ baseline:values/neg }} eV, {{ baseline:runs/0/s | .1f }} s"
    assert docs.render(text, src) == "ν 0.223, −4.63 eV, 1.5 s"
    with pytest.raises(InputError, match="t:1: no 'hill.E' in"):
        docs.render("{{ baseline:values/hill.E }}", src, "t")
    with pytest.raises(InputError, match="unknown source 'nope'"):
        docs.render("{{ nope:x }}", src, "t")
    with pytest.raises(InputError, match="source 'bench_fit'"):
        docs.render("{{ bench_fit:result }}", src, "t")


def test_scene_table_reads_scenes_by_name():
    src = {"reference": {"macroscale": {"polycrystal_E_GPa": {"value": 160.0}, "polycrystal_nu": {"value": 0.22},
                                         "sound_speed_m_s": {"rod": {"value": 8290.0}}}},
           "baseline": {"values": {"hill.E_GPa": 164.5, "hill.nu": 0.2229, "scenes.tension_48.E_GPa": 163.0,
                                   "scenes.tension_48.nu": 0.2254, "scenes.rod.measured_m_s": 8400.4,
                                   "scenes.rod.theory_m_s": 8406.0}}}
    table = docs.table_scenes(src)
    assert "| `tension_48` | E 163.00 GPa, ν 0.2254 | E 164.50 GPa, ν 0.2229 | E 160 GPa, ν 0.22 |" in table
    assert "| `rod` | 8400 m/s | 8406 m/s | 8290 m/s |" in table


def test_record_stores_the_last_json_line_with_its_context(tmp_path):
    import sys

    cmd = [sys.executable, "-c", "print('progress 1/2'); print('{\"rate\": 2.5}')"]
    rec = json.loads(docs.record(tmp_path, "bench_x", cmd).read_text())
    assert rec["result"] == {"rate": 2.5}
    assert shlex.split(rec["command"]) == cmd and rec["cpu_count"] >= 1
    assert rec["load_avg_1min_before"] >= 0 and rec["load_avg_1min_after"] >= 0
    with pytest.raises(InputError, match="not a JSON object"):
        docs.record(tmp_path, "bench_y", [sys.executable, "-c", "print('no json')"])
    with pytest.raises(InputError, match="exit 3"):
        docs.record(tmp_path, "bench_z", [sys.executable, "-c", "import sys; sys.exit(3)"])
    assert not (tmp_path / "docs" / "data" / "bench_y.json").exists()
