rule numerics_stress_tests:
    """Numerical stability stress tests (CFL sweep, long runs, large strain) -> stability.json."""
    input:
        potential="results/stability/best.tersoff",
    output:
        "results/benchmarks/stability.json",
    log:
        "results/logs/numerics_stress_tests.log",
    benchmark:
        "results/benchmarks/rules/numerics_stress_tests.tsv"
    # among the long jobs after the screen (13-17 s), as the paper scenes: at 0 it ran in the pipeline's tail
    priority: 1
    conda:
        ENV
    threads: config["dem"]["threads"]  # DEM runs, as a scene: at 2 it waited for fit_pareto's core (4 min idle)
    shell:
        "NUMBA_NUM_THREADS={threads} python3 benchmarks/stability_tests.py --potential {input.potential} "
        "--out results/benchmarks > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"


rule report:
    """results/report/{report.md, report_page.html, summary.json} and the figures (the page and the figures also registered for --report)."""
    input:
        targets="results/targets/targets.json",
        fit="results/fit/fit.json",
        properties="results/properties/best.json",
        reference=config["reference"],
        convergence="results/fit/convergence.png",
        fit_extras="results/fit/fit_extras.json",
        pareto="results/fit/pareto.json",
        scenes=expand("results/dem/{scene}/summary.json", scene=SCENES),
        lammps_references=expand(
            "results/dem/{scene}/lammps_reference.json", scene=CRYSTAL_SCENES
        ),
        stability="results/stability/summary.md",
        numerics="results/benchmarks/stability.json",
        rule_times=rule_benchmarks,
        nonlinear=NONLINEAR_REFERENCE + NONLINEAR_DFT,  # read through fit.json's settings
    output:
        md="results/report/report.md",
        summary="results/report/summary.json",
        html=report(
            "results/report/report_page.html",
            category="Tables",
            caption="../report/tables.rst",
        ),
        figures=report(
            directory("results/report/figures"),
            patterns=["{name}.png"],
            category="Figures",
            caption="../report/figures.rst",
        ),
    log:
        "results/logs/report.log",
    conda:
        ENV
    threads: config["threads"]  # the waves' figures beside the rest: the last job, alone (measured 12 s on one core)
    params:
        scene_dirs=scene_dirs,
    shell:
        "msdem report --threads {threads} --targets {input.targets} --fit {input.fit} --properties {input.properties} "
        "--reference {input.reference} --scenes {params.scene_dirs} --convergence {input.convergence} "
        "--fit-extras {input.fit_extras} "
        "--stability {input.stability} --numerics {input.numerics} --pareto {input.pareto} --rule-times {input.rule_times} "
        "--outdir results/report > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc) && mkdir -p {output.figures} && cp results/report/*.png {output.figures}/"


rule report_last_good:
    """results/report/last_good/: a copy of the newest complete report. Snakemake removes a job's
    outputs before it runs it, so a failing report job leaves no report.md; this rule runs only after
    the report job succeeded, and a failing one leaves its copy untouched."""
    input:
        md="results/report/report.md",
        html="results/report/report_page.html",
        summary="results/report/summary.json",
        figures="results/report/figures",
    output:
        md="results/report/last_good/report.md",
        html="results/report/last_good/report_page.html",
        summary="results/report/last_good/summary.json",
        figures=directory("results/report/last_good/figures"),
    log:
        "results/logs/report_last_good.log",
    conda:
        ENV
    shell:
        "(cp {input.md} {output.md} && cp {input.html} {output.html} && cp {input.summary} {output.summary} "
        "&& cp -r {input.figures} {output.figures}) > {log} 2>&1 || (rc=$?; tail -n 1 {log} >&2; exit $rc)"
