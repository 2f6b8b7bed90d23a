# msdem pipeline: targets -> fit -> stability -> DEM scenes -> report (Symmetry 2021, 13, 219).
# Run: snakemake --cores 2 all   (config/config.yaml; --configfile config/ci.yaml for the small one)
from pathlib import Path

from snakemake.utils import min_version, validate

min_version("8.0")


if not workflow.overwrite_configfiles:  # --configfile X replaces the defaults (each config is complete)

    configfile: "config/config.yaml"



validate(config, "workflow/schemas/config.schema.yaml")

THREADS = config.get("threads", 2)
CONFIG_FILE = "results/config/effective.yaml"  # the merged config every msdem command reads
EXECUTION_ONLY = ("fit_chunks",)  # how jobs are cut, not what they compute: kept out of the effective config


rule effective_config:
    """The merged configuration (config files and --config overrides), as one YAML file."""
    output:
        CONFIG_FILE,
    params:
        config={k: v for k, v in config.items() if k not in EXECUTION_ONLY},
    run:
        import yaml
        from msdem.io_utils import atomic_write_text

        atomic_write_text(output[0], yaml.safe_dump(dict(params.config), sort_keys=False))


include: "workflow/rules/targets.smk"
include: "workflow/rules/properties.smk"
include: "workflow/rules/fit.smk"
include: "workflow/rules/stability.smk"
include: "workflow/rules/dem.smk"
include: "workflow/rules/report.smk"


rule all:
    input:
        "results/targets/targets.json",
        "results/properties/paper_table2.json",
        "results/fit/fit.json",
        "results/report/report.md",


rule fit_only:
    """targets -> fit -> stability screen: stops at results/fit/best.tersoff."""
    input:
        "results/fit/best.tersoff",
