rule targets:
    """The properties the fit must match (tabulated Table 1 by default)."""
    input:
        config=CONFIG_FILE,
        reference=config["reference"],
    output:
        "results/targets/targets.json",
    log:
        "results/logs/targets.log",
    conda:
        ENV
    shell:
        "msdem targets --config {input.config} --output {output} 2> {log}"
