# Settings and input functions shared by the rules (config validated and filled in by the Snakefile).
import json
import sys
from pathlib import Path

from msdem.stability import (
    MD_RUNS,
)  # the screen's MD runs: boundary conditions and "hot" (their one home)

from msdem.config import write_stage_configs
from msdem.nonlinear import dft_record_path

# Each stage's settings in its own file, results/config/<stage>.yaml (scenes/<scene>.yaml per scene),
# written now and only when its content changed: a rule depends on the settings it reads alone, so a
# new or changed scene reruns that scene (and the report), never the fit (msdem.config.stage_configs).
# Not by `snakemake --unlock`: given without the killed run's --configfile, it would write
# config/config.yaml's settings, and the recovering run, writing them back, would rerun every stage
STAGE_CONFIG = write_stage_configs(
    config, "results/config", write="--unlock" not in sys.argv[1:]
)
FIT_CHUNKS = config[
    "fit_chunks"
]  # e.g. --config fit_chunks=16 (the Slurm profile sets it)
STAB = config["stability"]
# the nonlinear reference of the walks, the front and the screen (fit.manifold.nonlinear_reference): an input
# where it is set (a list, empty when it is not)
NONLINEAR_REFERENCE = (
    [config["fit"]["manifold"]["nonlinear_reference"]]
    if config["fit"]["manifold"]["nonlinear_reference"]
    else []
)
# the DFT nonlinear record that reference names (its dft_record), read by the screen's sign rule and the report
NONLINEAR_DFT = [
    path for path in (dft_record_path(ref) for ref in NONLINEAR_REFERENCE) if path
]
SCENES = list(config["dem"]["scenes"])
ENV = "../envs/msdem.yaml"


def scene_config(wildcards):
    """results/config/scenes/<scene>.yaml: the settings of one scene (and the scenes' shared ones)."""
    return STAGE_CONFIG[f"scenes/{wildcards.scene}"]


def screened_candidates(wildcards=None):
    """The k best distinct fit candidates (known once the fit checkpoint has run) and the paper's set."""
    with open(checkpoints.fit.get().output.candidate_list) as fh:
        names = [c["name"] for c in json.load(fh)][: STAB["candidates"]]
    return names + ["paper"]


def static_records():
    """The screen's records that need no MD: phonons and transferability of every candidate."""
    return expand(
        "results/stability/runs/{cand}.{kind}.json",
        cand=screened_candidates(),
        kind=["phonons", "transfer"],
    )


def md_records(cands):
    """The MD run records (each boundary condition and the hot run) of the candidates `cands`."""
    return expand("results/stability/runs/{cand}.md.{bc}.json", cand=cands, bc=MD_RUNS)


def lazy_step_next(k):
    """The candidate whose MD runs the lazy screen's step k asked for (None: the winner is decided)."""
    with open(checkpoints.stability_step.get(k=k).output[0]) as fh:
        return json.load(fh)["next"]


def lazy_steps_asked(steps):
    """The candidates whose MD runs the lazy screen's steps 0..steps-1 asked for, in order."""
    return [lazy_step_next(k) for k in range(steps)]


def lazy_step_records(wildcards):
    """Step k's records: the static ones and the MD runs of the candidates steps 0..k-1 asked for."""
    return static_records() + md_records(lazy_steps_asked(int(wildcards.k)))


def md_screened_candidates():
    """The candidates whose MD runs the screen uses: every one (stability.lazy: false), or those the
    lazy screen's steps asked for until a step had the winner decided."""
    cands = screened_candidates()
    if not STAB["lazy"]:
        return cands
    asked = []
    for k in range(len(cands) + 1):
        nxt = lazy_step_next(k)
        if nxt is None:
            return asked
        asked.append(nxt)
    raise ValueError(
        "lazy screen: more steps than candidates (results/stability/lazy/)"
    )


def screen_records(wildcards):
    """Every run record the selection reads: phonons and transferability of each candidate, MD under
    each boundary condition and hot of the candidates the screen ran."""
    return static_records() + md_records(md_screened_candidates())


def screened_potentials(wildcards):
    """The .tersoff files of the screened candidates (the winner is copied from one of them)."""
    return [potential_of(c) for c in screened_candidates()]


def potential_of(cand):
    """The .tersoff file of a screened candidate: the paper's set, or a fit candidate."""
    return (
        config["potential"]
        if cand == "paper"
        else f"results/fit/candidates/{cand}.tersoff"
    )


def candidate_potential(wildcards):
    return potential_of(wildcards.cand)


def mpi_launcher(wildcards, threads, resources):
    """'srun --mpi=pmi2 -n 4 --cpus-per-task=8' when a profile gives the rule resources mpi and
    tasks > 1 (MPI runs); nothing otherwise: the scene then runs as one process. An srun launcher
    gets --cpus-per-task (cpus_per_task, else threads, as the Slurm executor sizes the job): since
    Slurm 22.05 srun no longer takes it from the job. Other launchers (mpiexec) get none.
    """
    mpi, tasks = resources.get("mpi"), int(resources.get("tasks", 1) or 1)
    if not (mpi and tasks > 1):
        return ""
    if str(mpi).split()[0] != "srun":
        return f"{mpi} -n {tasks}"
    cpus = int(resources.get("cpus_per_task") or threads)
    return f"{mpi} -n {tasks} --cpus-per-task={cpus}"


def rank_threads(wildcards, threads, resources):
    """numba threads per process: on a cluster each task has its own cpus_per_task; locally the
    job's `threads` cores are shared by its tasks (Snakemake counts the job as `threads` cores).
    """
    tasks = int(resources.get("tasks", 1) or 1) if resources.get("mpi") else 1
    if tasks > 1 and resources.get("cpus_per_task"):
        return int(resources.get("cpus_per_task"))
    return max(1, threads // tasks)


def scene_priority(wildcards):
    """A scene job's Snakemake priority: dem.scenes.<scene>.priority (the paper's six first in config.yaml)."""
    return int(config["dem"]["scenes"][wildcards.scene]["priority"])


def scene_potential(wildcards):
    """dem.scenes.<scene>.potential: 'paper' = the config's potential file, else the screen's winner."""
    if config["dem"]["scenes"][wildcards.scene].get("potential", "selected") == "paper":
        return config["potential"]
    return "results/stability/best.tersoff"


def scene_properties(wildcards):
    """The properties of the scene's potential (`scene_potential`)."""
    if config["dem"]["scenes"][wildcards.scene].get("potential", "selected") == "paper":
        return "results/properties/paper_table2.json"
    return "results/properties/best.json"


def scene_dirs(wildcards, input):
    """The scenes' folders (results/dem/<scene>), for `msdem report --scenes`."""
    return " ".join(str(Path(s).parent) for s in input.scenes)


def rule_benchmarks(wildcards):
    """The `benchmark:` files whose wall times the report lists (declared, so none is read "when present")."""
    bench = "results/benchmarks/rules"
    return (
        [
            f"{bench}/fit.tsv",
            f"{bench}/fit_pareto.tsv",
            f"{bench}/properties_paper.tsv",
            f"{bench}/numerics_stress_tests.tsv",
        ]
        + (
            expand(f"{bench}/fit_starts_{{chunk}}.tsv", chunk=range(FIT_CHUNKS))
            if FIT_CHUNKS > 1
            else []
        )
        + expand(
            f"{bench}/stability_md_{{cand}}_{{bc}}.tsv",
            cand=md_screened_candidates(),
            bc=MD_RUNS,
        )
        + [f"{bench}/fit_extras.tsv"]
        + expand(f"{bench}/dem_{{scene}}.tsv", scene=SCENES)
    )
