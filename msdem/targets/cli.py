"""`msdem targets`: write targets.json (the properties the fit must match)."""

from __future__ import annotations

import logging

from msdem.errors import InputError

log = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser("targets", help="write targets.json (the properties the fit must match)")
    p.add_argument("--config", required=True, help="workflow config YAML")
    p.add_argument("--output", required=True, help="targets.json to write")
    p.add_argument("--cache", default=None, help="PySCF SCF cache folder (default: pyscf_cache next to --output)")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    from msdem.config import load_config
    from msdem.targets import tabulated_targets, write_targets

    config = load_config(args.config)
    source = config["targets"]["source"]
    if source == "tabulated":
        targets = tabulated_targets(config["reference"])
    elif source == "pyscf":
        from pathlib import Path

        from msdem.targets.pyscf_dft import pyscf_targets

        cache = args.cache or Path(args.output).parent / "pyscf_cache"
        targets = pyscf_targets(config["targets"].get("pyscf"), cache, where=str(args.config),
                                threads=config.get("threads"))
    else:
        raise InputError(f"{args.config}: targets.source: '{source}' is not implemented (use 'tabulated' or 'pyscf')")
    write_targets(targets, args.output)
    log.info("wrote %s (%s)", args.output, source)
    return 0
