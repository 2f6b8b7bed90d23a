rule properties_best:
    """Diamond properties of the screen's winner: the constants the scenes and the report read."""
    input:
        "results/stability/best.tersoff",
    output:
        "results/properties/best.json",
    log:
        "results/logs/properties_best.log",
    conda:
        ENV
    shell:
        "msdem properties {input} --output {output} > {log} 2>&1"


rule dem_scene:
    """One coupled DEM scene: tetrahedral elements with 8 n³-atom samples, n = dem.sample.cells
    (runnable alone: snakemake results/dem/<scene>/summary.json)."""
    input:
        potential="results/stability/best.tersoff",
        properties="results/properties/best.json",
        config=CONFIG_FILE,
    output:
        summary="results/dem/{scene}/summary.json",
        data="results/dem/{scene}/{scene}.nc",
    log:
        "results/logs/dem_{scene}.log",
    benchmark:
        "results/benchmarks/rules/dem_{scene}.tsv"
    wildcard_constraints:
        scene="|".join(SCENES) if SCENES else "none",
    conda:
        ENV
    threads: config["threads"]
    params:
        launcher=mpi_launcher,
        rank_threads=rank_threads,
    shell:
        "{params.launcher} msdem dem-scene --config {input.config} --scene {wildcards.scene} "
        "--potential {input.potential} --properties {input.properties} --outdir results/dem/{wildcards.scene} "
        "--threads {params.rank_threads} --resume > {log} 2>&1"
