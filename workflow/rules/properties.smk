rule properties_paper:
    """Diamond properties of the paper's Table 2 set (its Table 1 'calculated' column)."""
    input:
        config["potential"],
    output:
        "results/properties/paper_table2.json",
    log:
        "results/logs/properties_paper.log",
    benchmark:
        "results/benchmarks/rules/properties_paper.tsv"
    conda:
        ENV
    threads: 1
    shell:
        "msdem properties {input} --output {output} > {log} 2>&1"
