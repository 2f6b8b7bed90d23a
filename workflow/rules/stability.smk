rule stability_md:
    """LAMMPS MD of a 4x4x4-cell cube: Langevin at the temperature, then NVE, then a quench and the verdict.

    {bc} is a boundary condition at stability.temperature, or "hot": xyz at stability.hot_temperature.
    """
    input:
        candidate_potential,
    output:
        "results/stability/runs/{cand}.md.{bc}.json",
    log:
        "results/logs/stability/{cand}.md.{bc}.log",
    benchmark:
        "results/benchmarks/rules/stability_md_{cand}_{bc}.tsv"
    wildcard_constraints:
        bc="|".join(MD_RUNS),
    priority: 10  # on the critical path: before fit_extras and properties_paper, which only the report reads
    conda:
        ENV
    threads: 1
    params:
        steps=STAB["steps"],
        bc=lambda wildcards: "xyz" if wildcards.bc == "hot" else wildcards.bc,
        temperature=lambda wildcards: (
            STAB["hot_temperature"] if wildcards.bc == "hot" else STAB["temperature"]
        ),
        thermalize=STAB["thermalize_fraction"],
        seed=STAB["seed"],
    shell:
        "msdem stability-md {input} --name {wildcards.cand} --bc {params.bc} --run-name {wildcards.bc} "
        "--steps {params.steps} --temperature {params.temperature} --thermalize-fraction {params.thermalize} "
        "--seed {params.seed} --output {output} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule stability_phonons:
    input:
        candidate_potential,
    output:
        "results/stability/runs/{cand}.phonons.json",
    log:
        "results/logs/stability/{cand}.phonons.log",
    priority: 10  # on the critical path: before fit_extras and properties_paper, which only the report reads
    conda:
        ENV
    threads: 1
    shell:
        "msdem stability-phonons {input} --name {wildcards.cand} --output {output} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule transferability:
    input:
        potential=candidate_potential,
        reference=config["fit"]["manifold"]["reference"],  # the walks' held-out references: one file
        nonlinear=NONLINEAR_REFERENCE,
        nonlinear_dft=NONLINEAR_DFT,  # read through the reference's dft_record
    output:
        "results/stability/runs/{cand}.transfer.json",
    log:
        "results/logs/stability/{cand}.transfer.log",
    priority: 10  # on the critical path: before fit_extras and properties_paper, which only the report reads
    conda:
        ENV
    threads: 1
    params:
        dft_sign_rule=(
            "--dft-sign-rule" if STAB["dft_sign_rule"] else "--no-dft-sign-rule"
        ),
    shell:
        "msdem transferability {input.potential} --name {wildcards.cand} --reference {input.reference} "
        "--nonlinear-reference '{input.nonlinear}' {params.dft_sign_rule} --output {output} > {log} 2>&1 "
        "|| (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule stability_candidates:
    """candidates.json for the selection: the screened fit candidates plus the paper's set (its loss
    from fit.json, shown for comparison; it is eligible only if its loss is within tolerance).
    """
    input:
        config=STAGE_CONFIG["stability"],
        cands="results/fit/candidates/candidates.json",
        fit="results/fit/fit.json",
    output:
        "results/stability/candidates.json",
    log:
        "results/logs/stability_candidates.log",
    priority: 10  # on the critical path: before fit_extras and properties_paper, which only the report reads
    conda:
        ENV
    shell:
        "msdem stability-candidates --config {input.config} --fit-candidates {input.cands} --fit {input.fit} "
        "--output {output} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


checkpoint stability_step:
    """Step k of the lazy screen (stability.lazy): from the static records of every candidate and the
    MD runs steps 0..k-1 asked for, which candidate's MD runs decide the winner next (none: decided).
    """
    input:
        candidates="results/stability/candidates.json",
        runs=lazy_step_records,
        steps=lambda wildcards: expand(
            "results/stability/lazy/step{k}.json", k=range(int(wildcards.k))
        ),
    output:
        "results/stability/lazy/step{k}.json",
    log:
        "results/logs/stability/step{k}.log",
    wildcard_constraints:
        k=r"\d+",
    priority: 10  # on the critical path: before fit_extras and properties_paper, which only the report reads
    conda:
        ENV
    params:
        rel_tol=STAB["loss_tolerance"],
        abs_tol=STAB["loss_tolerance_abs"],
    shell:
        "msdem stability-next --candidates {input.candidates} --runs {input.runs} --output {output} "
        "--loss-tolerance {params.rel_tol} --loss-tolerance-abs {params.abs_tol} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule stability_select:
    """Among stable candidates within the loss tolerance of the best, the most transferable wins
    (stability.lazy: the MD runs of the candidates the lazy screen's steps asked for).
    """
    input:
        candidates="results/stability/candidates.json",
        runs=screen_records,
        potentials=screened_potentials,
    output:
        best="results/stability/best.tersoff",
        summary="results/stability/summary.json",
        md="results/stability/summary.md",
    log:
        "results/logs/stability_select.log",
    priority: 10  # on the critical path: before fit_extras and properties_paper, which only the report reads
    conda:
        ENV
    params:
        rel_tol=STAB["loss_tolerance"],
        abs_tol=STAB["loss_tolerance_abs"],
        lazy="--lazy" if STAB["lazy"] else "--no-lazy",
    shell:
        "msdem stability-select --candidates {input.candidates} --runs {input.runs} --output-potential {output.best} "
        "--summary {output.summary} --summary-md {output.md} --loss-tolerance {params.rel_tol} "
        "--loss-tolerance-abs {params.abs_tol} {params.lazy} > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"
