SCENES = list((config.get("dem") or {}).get("scenes", {}))


def mpi_launcher(wildcards, resources):
    """'srun --mpi=pmi2 -n 4' when a profile gives the rule resources mpi and tasks > 1 (MPI runs);
    nothing otherwise: the scene then runs as one process."""
    mpi, tasks = resources.get("mpi"), int(resources.get("tasks", 1) or 1)
    return f"{mpi} -n {tasks}" if mpi and tasks > 1 else ""


def rank_threads(wildcards, threads, resources):
    """numba threads per process: on a cluster each task has its own cpus_per_task; locally the
    job's `threads` cores are shared by its tasks (Snakemake counts the job as `threads` cores)."""
    tasks = int(resources.get("tasks", 1) or 1) if resources.get("mpi") else 1
    if tasks > 1 and resources.get("cpus_per_task"):
        return int(resources.get("cpus_per_task"))
    return max(1, threads // tasks)


rule properties_best:
    input:
        "results/fit/best.tersoff",
    output:
        "results/properties/best.json",
    log:
        "results/logs/properties_best.log",
    shell:
        "msdem properties {input} --output {output} > {log} 2>&1"


rule dem_scene:
    """One coupled DEM scene: tetrahedral elements with 64-atom samples (runnable alone:
    snakemake results/dem/<scene>/summary.json)."""
    input:
        potential="results/fit/best.tersoff",
        config=CONFIG_FILE,
    output:
        summary="results/dem/{scene}/summary.json",
        data="results/dem/{scene}/{scene}.nc",
    log:
        "results/logs/dem_{scene}.log",
    benchmark:
        "results/benchmarks/rules/dem_{scene}.tsv"
    threads: THREADS
    wildcard_constraints:
        scene="|".join(SCENES) if SCENES else "none",
    params:
        launcher=mpi_launcher,
        rank_threads=rank_threads,
    shell:
        "{params.launcher} msdem dem-scene --config {input.config} --scene {wildcards.scene} --potential {input.potential} "
        "--outdir results/dem/{wildcards.scene} --threads {params.rank_threads} --checkpoint-every 20 --resume > {log} 2>&1"
