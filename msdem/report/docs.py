"""`msdem docs`: the measured numbers in docs/ and README.md are rendered from committed JSON, never typed in.

Templates `docs/templates/<name>.md.in` become the files of DOCS (`docs/<name>.md`, and README.md).
The placeholders (`{{ source:path | spec }}`, `{{ table:name }}`, `{{ fact:name }}`) and the rule that a
template holds no decimal number of its own are msdem.report.templates; the tables and facts are
msdem.report.doc_tables; the recorder of benchmarks is msdem.report.bench_record. This module is the
shell: which files a doc may quote (SOURCES), which docs there are (DOCS), and the command.

`msdem docs` rewrites the docs; `msdem docs --check` exits 1 when a committed doc differs from
what the sources give (the test suite runs the same check). `msdem docs --record NAME -- CMD ...`
runs a benchmark whose last stdout line is one JSON object and stores it as docs/data/NAME.json
with the command, date, CPU count and load average.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from msdem.report import templates
from msdem.report.bench_record import record
from msdem.report.doc_tables import (FACTS, GRAIN_ESTIMATES, PROPERTY_ROWS, SCENE_KEY, TABLES, table_grains,  # noqa: F401
                                     table_halo_scaling, table_scenes, table_slurm_run)
from msdem.report.templates import DECIMAL, PLACEHOLDER, check_template, fmt_value, walk  # noqa: F401

#: every file a doc may quote, relative to the repository root (JSON, or YAML for reference data)
SOURCES: dict[str, str] = {
    "baseline": "tests/regression/baseline.json",
    "reference": "config/reference/silicon.yaml",
    "paper_properties": "docs/data/paper_table2_properties.json",
    "bench_tersoff": "docs/data/bench_tersoff.json",
    "bench_samples": "docs/data/bench_samples_1thread.json",
    "bench_fit": "docs/data/bench_fit.json",
    "grain_convergence": "docs/data/grain_convergence.json",
    "time_vs_error": "docs/data/time_vs_error.json",
    "time_vs_error_huge": "docs/data/time_vs_error_huge.json",  # issue 34: the 10^5-element shock
    "time_vs_error_big": "docs/data/time_vs_error_big.json",  # issue 34: the pipeline's meshes (--big)
    "time_vs_error_selected": "docs/data/time_vs_error_selected.json",  # issue 34: the selected set
    "time_vs_error_si_tersoff": "docs/data/time_vs_error_si_tersoff.json",  # issue 34: LAMMPS's Si.tersoff
    "time_vs_error_repeat": "docs/data/time_vs_error_repeat.json",  # the small meshes again, minutes apart: the spread
    "default_vs_reference": "docs/data/default_vs_reference.json",
    "slurm_local": "docs/data/slurm_local.json",  # written by tests/cluster/slurm_local.sh
    "scaling_halo": "docs/data/scaling_halo.json",  # benchmarks/scaling.py --halo-only
    "pipeline_time": "docs/data/pipeline_time.json",  # benchmarks/pipeline_time.py
    "pipeline_time_cold": "docs/data/pipeline_time_cold.json",  # the same with MSDEM_JAX_CACHE empty (a fresh machine)
    "pipeline_time_cold_reverse": "docs/data/pipeline_time_cold_reverse.json",  # the same two commits in the other order
    "pipeline_time_cold_start": "docs/data/pipeline_time_cold_start.json",  # 987249c alone, cold, an hour before the records above
    "scene_modes": "docs/data/scene_modes.json",  # benchmarks/scene_modes.py: the scenes full against shared
    "pipeline_levers": "docs/data/pipeline_levers.json",  # by-hand measurements behind the cold pipeline's cuts
    "macro_step": "docs/data/macro_step.json",  # benchmarks/macro_step.py --json (issue 34 item 3)
    "polytypes": "config/reference/silicon_polytypes_pyscf.json",  # snakemake polytype_references
    "reference_run": "config/reference_run.yaml",
    "fit_run": "docs/data/fit_default_run.json",  # one default run's fit numbers, with the commit they came from
    "nonlinear_tradeoff": "docs/data/nonlinear_tradeoff.json",  # benchmarks/nonlinear_tradeoff.py
    "nonlinear_experiment": "config/reference/silicon_nonlinear_experiment.yaml",  # the fit's nonlinear reference
    "dft_nonlinear": "config/reference/silicon_nonlinear_pyscf.json",  # msdem nonlinear-references (PySCF record)
    "thermal_scene_seeds": "docs/data/thermal_scene_seeds.json",  # benchmarks/thermal_scene.py --seeds
    "thermal_noise": "docs/data/thermal_noise.json",  # benchmarks/thermal_noise.py --json (issue 31)
    "thermal_scene_paper": "docs/data/thermal_scene_paper.json",  # benchmarks/thermal_scene.py --json
    "thermal_scene_si": "docs/data/thermal_scene_lammps_si.json",  # the same, LAMMPS's Si.tersoff
    "thermal_scene_selected": "docs/data/thermal_scene_selected.json",  # the same, the default run's selected set
    "thermal_finite_size": "docs/data/thermal_finite_size.json",  # benchmarks/thermal_finite_size.py --json
    "thermal_expansion_300K": "docs/data/thermal_expansion_300K.json",  # benchmarks/thermal_expansion_vs_lammps.py
    "thermal_expansion_900K": "docs/data/thermal_expansion_900K.json",  # the same, 900 K, the selected set
    "thermal_expansion_qha_300K": "docs/data/thermal_expansion_qha_300K.json",  # benchmarks/thermal_expansion_qha.py
    "thermal_expansion_qha_900K": "docs/data/thermal_expansion_qha_900K.json",  # the same, 900 K, the selected set
    "thermal_elastic_300K": "docs/data/thermal_elastic_300K.json",  # benchmarks/thermal_elastic_constants.py
    "thermal_elastic_900K": "docs/data/thermal_elastic_900K.json",  # the same, 900 K, the selected set
    "thermal_vs_lammps": "docs/data/thermal_vs_lammps.json",  # benchmarks/thermal_vs_lammps.py --json
    "thermal_vs_lammps_csvr_seeds": "docs/data/thermal_vs_lammps_csvr_seeds.json",  # the same, csvr, three seeds
    "thermal_vs_lammps_nose_hoover": "docs/data/thermal_vs_lammps_nose_hoover.json",  # the same, fix nvt
}
#: the rendered docs: docs/templates/<name>.md.in -> this path (relative to the repository root)
DOCS: dict[str, str] = {"results": "docs/results.md", "performance": "docs/performance.md", "README": "README.md"}


def load_sources(root: Path) -> dict:
    """Every source file that exists under root, parsed (a missing one fails only where it is used)."""
    import yaml

    out = {}
    for name, rel in SOURCES.items():
        path = root / rel
        if path.is_file():
            text = path.read_text()
            out[name] = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    return out


def render(text: str, sources: dict, where: str = "template") -> str:
    """Fill every placeholder of a template from the sources, with this project's tables and facts."""
    return templates.render(text, sources, where, source_files=SOURCES, tables=TABLES, facts=FACTS)


def rendered_docs(root: Path) -> dict[Path, str]:
    """Each doc's path -> its text as the committed sources give it."""
    sources = load_sources(root)
    out = {}
    for name, rel in DOCS.items():
        tpl = root / "docs" / "templates" / f"{name}.md.in"
        header = (f"<!-- generated by `msdem docs` from docs/templates/{name}.md.in and the JSON it names; "
                  "edit the template, not this file -->\n")
        out[root / rel] = header + render(tpl.read_text(), sources, str(tpl.relative_to(root)))
    return out


def stale_docs(root: Path) -> list[Path]:
    return [p for p, text in rendered_docs(root).items() if not p.is_file() or p.read_text() != text]


def register(sub) -> None:
    p = sub.add_parser("docs", help="render docs/*.md from docs/templates and the committed JSON")
    p.add_argument("--root", default=".", help="repository root (default: the current folder)")
    p.add_argument("--check", action="store_true", help="only report docs that differ from their sources (exit 1)")
    p.add_argument("--record", metavar="NAME", default=None,
                   help="run the command after -- and store its JSON as docs/data/NAME.json")
    p.add_argument("command", nargs="*", help="with --record: the benchmark command (after --)")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    from msdem.io_utils import atomic_write_text

    root = Path(args.root).resolve()
    if args.record:
        print(f"wrote {record(root, args.record, args.command).relative_to(root)}")
        return 0
    if args.check:
        stale = stale_docs(root)
        for p in stale:
            print(f"msdem docs: {p.relative_to(root)} differs from its template and sources (run `msdem docs`)",
                  file=sys.stderr)
        return 1 if stale else 0
    for path, text in rendered_docs(root).items():
        if not path.is_file() or path.read_text() != text:
            atomic_write_text(path, text)
            print(f"wrote {path.relative_to(root)}")
    return 0
