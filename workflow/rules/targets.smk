rule targets:
    """The properties the fit must match (tabulated Table 1 by default)."""
    input:
        config=STAGE_CONFIG["targets"],
        reference=config["reference"],
    output:
        "results/targets/targets.json",
    log:
        "results/logs/targets.log",
    conda:
        ENV
    shell:
        "msdem targets --config {input.config} --output {output} 2> {log} || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule polytype_references:
    """PySCF sc, β-tin, bcc, fcc minus diamond (relaxed volumes) at the targets.pyscf setting of
    config/dft.yaml, k-point convergence checked (polytype_references block): the held-out references
    of config/reference/silicon_transferability.yaml. From an empty cache 23 SCFs, 3.6 core-hours
    (the committed record's scf_used_s: its SCFs' own times, one thread each, two at a time), so
    about 2 h on 2 cores; not in `all`: `snakemake --cores 2 polytype_references`. Each SCF is
    cached, so an interrupted run resumes."""
    input:
        config="config/dft.yaml",
    output:
        "results/dft/polytypes.json",
    log:
        "results/logs/polytype_references.log",
    conda:
        ENV
    threads: 2
    params:
        cmd="msdem polytype-references --config config/dft.yaml --cache results/dft/pyscf_cache",
    shell:
        # two processes of one thread each (β-tin and sc beside diamond, bcc and fcc: 7000 and 6000
        # SCF-seconds at the default meshes), then the merge, which finds every SCF in the cache
        "(OMP_NUM_THREADS=1 {params.cmd} --structures beta_tin sc --output {output}.part1 & p1=$!; "
        "OMP_NUM_THREADS=1 {params.cmd} --structures diamond bcc fcc --output {output}.part2 & p2=$!; "
        "wait $p1 && wait $p2) 2> {log} && {params.cmd} --output {output} 2>> {log} "
        "&& rm -f {output}.part1 {output}.part2"


rule nonlinear_references:
    """PySCF relaxed third-order constants, B′ and the uniaxial-strain curves along [100], [111], [110]
    at the targets.pyscf setting of config/dft.yaml (nonlinear_references block), each on the n³ mesh
    and the (n − 2)³ check mesh (msdem/targets/nonlinear_dft.py): the DFT record beside experiment,
    committed as config/reference/silicon_nonlinear_pyscf.json (its `cost`: SCF count, wall and CPU
    seconds). One PySCF thread; every SCF is cached, so an interrupted run resumes, and the record is
    rewritten after each part. The cache is committed (config/reference/pyscf_cache: the record's own points
    and whatever later SCFs were committed), so a fresh clone resumes too instead of recomputing them.
    Not in `all`: `snakemake --cores 1 nonlinear_references`.
    """
    input:
        config="config/dft.yaml",
        experiment="config/reference/silicon_nonlinear_experiment.yaml",
    output:
        "results/dft/nonlinear.json",
    log:
        "results/logs/nonlinear_references.log",
    conda:
        ENV
    threads: 1
    shell:
        "OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 msdem nonlinear-references "
        "--config {input.config} --experiment {input.experiment} --cache config/reference/pyscf_cache "
        "--output {output} 2> {log}"
