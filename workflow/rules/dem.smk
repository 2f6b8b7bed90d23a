rule properties_best:
    """Diamond properties of the screen's winner: the constants the scenes and the report read, as
    `msdem properties` gives them (by eq. 16 on the numba kernel: JAX's exact values to ~1e-9), copied from
    the winner's phonon record (computed there for Born's criteria; recomputing them here cost 12 s of JAX
    on the critical path)."""
    input:
        summary="results/stability/summary.json",
        potential="results/stability/best.tersoff",
        runs=screen_records,
    output:
        "results/properties/best.json",
    log:
        "results/logs/properties_best.log",
    priority: 10  # every scene waits for it
    conda:
        ENV
    shell:
        "msdem stability-properties --summary {input.summary} --runs {input.runs} --output {output} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


from msdem.scenes.spec import crystal_scene_names

CRYSTAL_SCENES = crystal_scene_names(
    config
)  # grains: single tension, and plate shocks: they get a LAMMPS reference


rule crystal_reference:
    """LAMMPS curve of a single-crystal scene's crystal: uniaxial stress (tension; y, z relaxed by
    fix box/relax) or uniaxial strain (plate: the Rankine-Hugoniot input), atoms minimized.

    `order` is for scheduling only: a paper-set scene's reference was ready at once and held a core,
    so properties_paper took the other when the targets were done and the fit (2 cores) waited for
    both (measured on a fresh clone: 22 s, one core idle for 16 of them); now all three become ready
    together and the fit's priority goes first.
    """
    input:
        potential=scene_potential,
        config=scene_config,
        order="results/targets/targets.json",
    output:
        "results/dem/{scene}/lammps_reference.json",
    log:
        "results/logs/crystal_reference_{scene}.log",
    benchmark:
        "results/benchmarks/rules/crystal_reference_{scene}.tsv"
    wildcard_constraints:
        scene="|".join(CRYSTAL_SCENES) if CRYSTAL_SCENES else "none",
    priority: scene_priority  # its scene's: the uniaxial-stress reference (15 s) gates crystal_tension_100
    conda:
        ENV
    shell:
        "msdem crystal-reference --config {input.config} --scene {wildcards.scene} "
        "--potential {input.potential} --output {output} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule dem_compile:
    """numba's sample kernels compiled once into the on-disk cache (a tiny tension and plate wave on
    the paper's set), on a core the screen leaves free, so that no scene pays the compilation.

    It needs no fit; `order` is for scheduling only: ready at once, it took the core the targets left
    and the fit (2 cores) waited for it (measured: 65 s); ready with the fit, it took the core the screen's
    static jobs left for a moment and the five MD runs of the screen then ran one at a time on the other
    (measured on a fresh clone: 60 s for 5 runs of 12 s); ready when the screen's MD runs are (its first
    step, or its candidate list without stability.lazy), it waits for them by priority.
    """
    input:
        config=STAGE_CONFIG["dem"],
        order=(
            "results/stability/lazy/step0.json"
            if STAB["lazy"]
            else "results/stability/candidates.json"
        ),
    output:
        "results/dem/numba_cache.json",
    log:
        "results/logs/dem_compile.log",
    benchmark:
        "results/benchmarks/rules/dem_compile.tsv"
    priority: 5  # before the report-only jobs (fit_extras, fit_pareto), after the screen's
    conda:
        ENV
    threads: config["dem"]["threads"]  # the scenes' count: one thread calls relax_batch_serial, more the prange loop
    shell:
        "msdem dem-compile --config {input.config} --output {output} --threads {threads} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule dem_scene:
    """One coupled DEM scene: tetrahedral elements with 8 n³-atom samples, n = dem.sample.cells
    (runnable alone: snakemake results/dem/<scene>/summary.json)."""
    input:
        potential=scene_potential,
        properties=scene_properties,
        config=scene_config,
        kernels="results/dem/numba_cache.json",
        reference=lambda wildcards: (
            [f"results/dem/{wildcards.scene}/lammps_reference.json"]
            if wildcards.scene in CRYSTAL_SCENES
            else []
        ),
    output:
        summary="results/dem/{scene}/summary.json",
        data="results/dem/{scene}/{scene}.nc",
    log:
        "results/logs/dem_{scene}.log",
    benchmark:
        "results/benchmarks/rules/dem_{scene}.tsv"
    wildcard_constraints:
        scene="|".join(SCENES) if SCENES else "none",
    priority: scene_priority
    conda:
        ENV
    threads: config["dem"]["threads"]
    params:
        launcher=mpi_launcher,
        rank_threads=rank_threads,
        reference=lambda wildcards, input: (
            f"--lammps-reference {input.reference}" if input.reference else ""
        ),
    shell:
        "{params.launcher} msdem dem-scene --config {input.config} --scene {wildcards.scene} "
        "--potential {input.potential} --properties {input.properties} --outdir results/dem/{wildcards.scene} "
        "--threads {params.rank_threads} {params.reference} --resume > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"
