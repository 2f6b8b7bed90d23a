"""README.md, docs/results.md and docs/performance.md are what `msdem docs` renders from the committed JSON:
a changed number in a source changes the doc, a typed-in decimal in a template is refused, and the
committed docs equal the generator's output (so they cannot go stale silently)."""

import json
import shlex
import shutil
from pathlib import Path

import pytest

from msdem.errors import InputError
from msdem.report import docs

ROOT = Path(__file__).resolve().parents[2]


def test_committed_docs_equal_the_generator_output():
    stale = docs.stale_docs(ROOT)
    assert not stale, f"run `msdem docs`: {[str(p.relative_to(ROOT)) for p in stale]} differ from their sources"


def test_readme_is_a_rendered_doc_with_its_measured_numbers_from_records(tmp_path):
    """README.md is rendered too; its fit numbers come from docs/data/fit_default_run.json (one default run,
    the commits named there), its polytype cost and k-check from the committed PySCF record."""
    assert docs.DOCS["README"] == "README.md"
    _copy_repo_sources(tmp_path)
    readme = docs.rendered_docs(tmp_path)[tmp_path / "README.md"]
    assert "scores 0.312 against Si(C)'s 0.232 (Si(C) misses the targets by 17.0 % RMS)" in readme
    assert "3.6 core-hours from an empty cache" in readme and "(largest change 0.016, fcc)" in readme
    path = tmp_path / docs.SOURCES["fit_run"]
    data = json.loads(path.read_text())
    assert all("from" in group for key, group in data.items() if isinstance(group, dict))  # each cites its run
    data["walk"]["si_c_score"] = 0.25
    path.write_text(json.dumps(data))
    assert "against Si(C)'s 0.250" in docs.rendered_docs(tmp_path)[tmp_path / "README.md"]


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
    """Tension against the self-consistent bounds and the same mesh's linear law, waves against their
    theory_m_s and linear rerun; a scene's rows come from its own keys (scenes.<name>.*), not its position."""
    src = {"reference": {"macroscale": {"polycrystal_E_GPa": {"value": 160.0}, "polycrystal_nu": {"value": 0.22},
                                         "sound_speed_m_s": {"rod": {"value": 8290.0}}}},
           "baseline": {"values": {"hill.E_GPa": 164.5, "hill.nu": 0.2229, "bounds.self_consistent.E_GPa": 164.72,
                                   "bounds.self_consistent.nu": 0.22269, "scenes.tension_48.E_GPa": 163.0,
                                   "scenes.tension_48.nu": 0.2254, "scenes.tension_48.linear_mesh_E_rel": 3.2e-5,
                                   "scenes.tension_48.linear_mesh_nu_abs": -1.04e-5,
                                   "scenes.tension_48.linear_mesh.E_GPa": 162.99,
                                   "scenes.rod.measured_m_s": 8400.4, "scenes.rod.theory_m_s": 8406.0,
                                   "scenes.rod.linear_reference_rel": 1.14e-4, "scenes.shear.measured_m_s": 5300.0}}}
    table = docs.table_scenes(src)
    assert ("| `tension_48` | E 163.00 GPa, ν 0.2254 | E +3.2e-05, ν −1.0e−05 | E 164.72 GPa, ν 0.2227 "
            "| E 160 GPa, ν 0.22 |") in table
    assert "| `rod` | 8400 m/s | +1.1e-04 | 8406 m/s | 8290 m/s |" in table
    assert "| `shear` | 5300 m/s | – | – | – |" in table  # what a scene lacks shows as –, not another's value
    assert "164.50" not in table and "linear_mesh" not in table  # Hill is not the theory; sub-keys are no scenes
    assert len(table.splitlines()) == 2 + 3


def _grains_source():
    est = {k: {"E_GPa": e, "nu": nu} for k, e, nu in (("voigt", 165.0, 0.21), ("hs_upper", 151.5, 0.23),
                                                      ("self_consistent", 150.0, 0.24), ("hill", 149.25, 0.245),
                                                      ("hs_lower", 148.5, 0.25), ("reuss", 135.0, 0.26))}
    rows = [{"elements_per_grain": 1.0, "grains_mean": 96.0, "E_GPa_mean": 153.0, "E_GPa_std": 0.25,
             "E_rel_self_consistent": 0.02, "nu_mean": 0.2312, "nu_std": 0.0004},
            {"elements_per_grain": 23.5, "grains_mean": 4.25, "E_GPa_mean": 149.7, "E_GPa_std": 1.5,
             "E_rel_self_consistent": -0.002, "nu_mean": 0.2401, "nu_std": 0.0021}]
    return {"grain_convergence": {"estimates": est, "rows": rows, "cells": [2, 2, 2], "elements": 48, "seeds": 3,
                                  "cubic_GPa": [160.0, 60.0, 80.0]}}


def test_grain_table_rows_and_estimates():
    table = docs.table_grains(_grains_source())
    lines = table.splitlines()
    assert lines[2] == "| 1.0 | 96 | 153.00 ± 0.25 | +2.000 % | 0.2312 ± 0.0004 |"
    assert lines[3] == "| 23.5 | 4 | 149.70 ± 1.50 | −0.200 % | 0.2401 ± 0.0021 |"
    # the estimates relative to the self-consistent E, computed, in order from Voigt down to Reuss
    assert lines[4:] == ["| Voigt | – | 165.00 | +10.000 % | 0.2100 |",
                         "| Hashin–Shtrikman upper | – | 151.50 | +1.000 % | 0.2300 |",
                         "| self-consistent | – | 150.00 | +0.000 % | 0.2400 |",
                         "| Hill | – | 149.25 | −0.500 % | 0.2450 |",
                         "| Hashin–Shtrikman lower | – | 148.50 | −1.000 % | 0.2500 |",
                         "| Reuss | – | 135.00 | −10.000 % | 0.2600 |"]


def test_grain_table_from_the_committed_study():
    """The committed JSON renders (every row, every estimate) and a missing key is named."""
    src = docs.load_sources(ROOT)
    study = src["grain_convergence"]
    table = docs.render("{{ table:grains }}", src, "t")
    assert len(table.splitlines()) == 2 + len(study["rows"]) + len(docs.GRAIN_ESTIMATES)
    first = study["rows"][0]
    assert f"| {first['E_GPa_mean']:.2f} ± {first['E_GPa_std']:.2f} |" in table
    broken = _grains_source()
    del broken["grain_convergence"]["rows"][0]["E_GPa_std"]
    with pytest.raises(InputError, match="table 'grains' needs 'E_GPa_std'"):
        docs.render("{{ table:grains }}", broken, "t")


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


def _slurm_record(**vs_local):
    cmp = {"quantities": 3, "within_tolerance": 3, "passed": True, "not_ok": [], "max_rel_deviation": 6e-13,
           "max_rel_deviation_key": "scenes.plate.measured_m_s", "max_tolerance_fraction": 2e-9,
           "max_tolerance_fraction_key": "scenes.plate.measured_m_s"}
    return {"date_utc": "d", "commit": "0123456789abcdef", "slurm": "slurm 22.05.8", "snakemake": "9",
            "executor_plugin": "2", "node_cpus": 2, "mpi_default": "none", "jobs_at_once": 4, "fresh_copy": True,
            "load_average_at_start": ["1", "2", "3"], "load_average_at_end": ["4", "5", "6"], "jobs_submitted": 51,
            "slurm_wall_s": 2400, "local_wall_s": None, "dem_launcher": "srun --mpi=pmi2 -n 2 --cpus-per-task=1",
            "scenes": {"plate": {"mpi_ranks": 2}}, "vs_local": {**cmp, **vs_local}, "vs_baseline": cmp}


def test_slurm_run_table_quotes_the_record():
    """docs/performance.md's Slurm section: the run's numbers and verdicts come from its record."""
    text = docs.table_slurm_run({"slurm_local": _slurm_record()})
    assert "Slurm jobs submitted: 51" in text and "2400 s (40 min)" in text and "not run (LOCAL_SUMMARY)" in text
    assert "3 of 3 quantities within tolerance (all within tolerance) | 6.0e-13" in text
    failed = docs.table_slurm_run({"slurm_local": _slurm_record(passed=False, within_tolerance=2, not_ok=["fit.x"])})
    assert "2 of 3 quantities within tolerance (NOT within tolerance: fit.x)" in failed


def test_halo_scaling_table_quotes_the_record():
    """docs/performance.md's halo section: each row's bytes from its exchange's field of the record
    (the halo path's per-rank sends, the allreduce path's reduced vector), and the projection's shares."""
    import json
    from pathlib import Path

    rec = json.loads((Path(__file__).parents[2] / "docs" / "data" / "scaling_halo.json").read_text())
    halo = {**rec["bytes_vs_mesh"][0], "exchange": "halo", "halo_bytes_per_step_per_rank": [1234.0, 1200.0],
            "reduced_bytes_per_step_per_rank": 0.0}
    allr = {**halo, "exchange": "allreduce", "halo_bytes_per_step_per_rank": [0.0, 0.0],
            "reduced_bytes_per_step_per_rank": 98765.0}
    proj = {**rec["projection"]["assumed_network"][0], "comm_share": 0.0123, "allreduce_comm_share": 0.456}
    text = docs.table_halo_scaling({"scaling_halo": {**rec, "bytes_vs_mesh": [halo, allr],
                                                     "projection": {"assumed_network": [proj]}}})
    assert "| halo | 1234 |" in text and "| allreduce | 98765 |" in text
    assert "| 1.23 % | 45.6 % |" in text and "GPU per-element time: not measured" in text


def test_the_dft_toec_k_check_fact_names_the_deciding_mesh_and_what_fails():
    """The README's words on the PySCF constants' k-check follow the record: before the finer mesh, the coarser
    change and the finer check named as still to come; with it, the finer change decides, passing or not."""
    from msdem.report.doc_tables import fact_dft_toec_k_check

    st = {"kmesh": [6] * 3, "kmesh_fine": [8] * 3, "toec_kmesh": [8] * 3, "toec_kmesh_fine": [10] * 3, "k_tol_GPa": 10.0}
    coarse = {"C111": -17.7, "C112": 3.0}
    words = fact_dft_toec_k_check({"dft_nonlinear": {"settings": st, "toec": {"k_change_GPa": coarse}}})
    assert "from 6³ to 8³ C111 moves by −17.7 GPa" in words and "C112" not in words
    assert words.endswith("the 10³ check, which decides, is not yet computed")
    passing = {"toec": {"k_change_GPa": coarse, "k_change_fine_GPa": {"C111": -7.6, "C112": 1.0}}}
    words = fact_dft_toec_k_check({"dft_nonlinear": {"settings": st, **passing}})
    assert "from 8³ to 10³ every constant moves by at most 7.6 GPa (C111" in words and "passes" in words
    assert "not yet computed" not in words
    failing = {"toec": {"k_change_GPa": coarse, "k_change_fine_GPa": {"C111": -10.5, "C112": 1.0}}}
    words = fact_dft_toec_k_check({"dft_nonlinear": {"settings": st, **failing}})
    assert "from 8³ to 10³ C111 moves by −10.5 GPa" in words and "passes" not in words.split("(")[0]
