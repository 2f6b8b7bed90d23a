rule fit_starts:
    """One block of the random starts (fit_chunks > 1: the starts become separate, e.g. cluster, jobs)."""
    input:
        targets="results/targets/targets.json",
        config=STAGE_CONFIG["fit"],
    output:
        "results/fit/starts/block{chunk}.json",
    log:
        "results/logs/fit_starts/block{chunk}.log",
    benchmark:
        "results/benchmarks/rules/fit_starts_{chunk}.tsv"
    wildcard_constraints:
        chunk=r"\d+",
    conda:
        ENV
    threads: 1
    shell:
        "msdem fit-starts --targets {input.targets} --config {input.config} --chunk {wildcards.chunk} "
        f"--chunks {FIT_CHUNKS} --output {{output}} --threads {{threads}} > {{log}} 2>&1 || (rc=$?; tail -n 1 {{log}} >&2; exit $rc)"


checkpoint fit:
    """Tersoff fit (eq. 13): forward-mode AD + L-BFGS-B from many starts, then the manifold walks."""
    input:
        targets="results/targets/targets.json",
        config=STAGE_CONFIG["fit"],
        heldout_reference=config["fit"]["manifold"]["reference"],  # the walks' held-out references
        nonlinear_reference=NONLINEAR_REFERENCE,
        blocks=(
            expand("results/fit/starts/block{chunk}.json", chunk=range(FIT_CHUNKS))
            if FIT_CHUNKS > 1
            else []
        ),
    output:
        best_by_loss="results/fit/best_by_loss.tersoff",
        fit_json="results/fit/fit.json",
        candidates="results/fit/candidates.nc",
        candidate_list="results/fit/candidates/candidates.json",
    log:
        "results/logs/fit.log",
    benchmark:
        "results/benchmarks/rules/fit.tsv"
    priority: 20  # first: properties_paper (1 core) would hold the fit's 2 back
    conda:
        ENV
    threads: config["threads"]
    params:
        blocks=lambda wildcards, input: (
            ("--starts-from " + " ".join(input.blocks)) if FIT_CHUNKS > 1 else ""
        ),
    shell:
        "msdem fit --targets {input.targets} --config {input.config} --outdir results/fit --threads {threads} "
        "{params.blocks} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule fit_extras:
    """What only the report reads (off the critical path): the Fig. 2 optimizer comparison and the
    held-out comparison of the walked candidates with the published sets.

    `order` is for scheduling only: without it this job (and fit_pareto after it, 1 core each) took a
    core whenever the screen left one free, so the screen's MD runs waited for it and the 2-thread
    paper scenes waited for fit_pareto (measured on a fresh clone: one core idle for 270 s); with it
    both start once the paper scenes can. Their priority (4) is above the scenes' (1-3): the pair is a
    ~100 s one-core chain that the report waits for, so it runs beside the one-thread scenes from the
    start instead of alone at the end (measured on a fresh clone: fit_pareto ran 75 s alone, one core
    idle, while the scenes had gone first).
    """
    input:
        targets="results/targets/targets.json",
        config=STAGE_CONFIG["fit"],
        fit_json="results/fit/fit.json",
        candidate_list="results/fit/candidates/candidates.json",
        heldout_reference=config["fit"]["manifold"]["reference"],
        nonlinear_reference=NONLINEAR_REFERENCE,
        order="results/properties/best.json",
    output:
        extras="results/fit/fit_extras.json",
        convergence=report(
            "results/fit/convergence.png",
            caption="../report/convergence.rst",
            category="Fit",
        ),
        convergence_nc="results/fit/convergence.nc",
    log:
        "results/logs/fit_extras.log",
    benchmark:
        "results/benchmarks/rules/fit_extras.tsv"
    priority: 4  # above the scenes (see the docstring)
    conda:
        ENV
    threads: 1
    shell:
        "msdem fit-extras --targets {input.targets} --config {input.config} --fitdir results/fit > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule fit_pareto:
    """Trade-off front: the held-out error minimized at rising target RMS, from the best walked exact fit."""
    input:
        targets="results/targets/targets.json",
        config=STAGE_CONFIG["fit"],
        fit_extras="results/fit/fit_extras.json",
        candidates="results/fit/candidates.nc",
        candidate_list="results/fit/candidates/candidates.json",
        heldout_reference=config["fit"]["manifold"]["reference"],
        nonlinear_reference=NONLINEAR_REFERENCE,
    output:
        "results/fit/pareto.json",
    log:
        "results/logs/fit_pareto.log",
    benchmark:
        "results/benchmarks/rules/fit_pareto.tsv"
    priority: 4  # the tail of fit_extras' chain, above the scenes
    conda:
        ENV
    threads: 1
    shell:
        "msdem fit-pareto --targets {input.targets} --config {input.config} --fit {input.fit_extras} "
        "--candidates {input.candidates} --candidate-list {input.candidate_list} --output {output} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"
