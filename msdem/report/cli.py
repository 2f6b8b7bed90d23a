"""`msdem report` (tables, figures, summary.json) and `msdem regress` (the CI regression check)."""

from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("report", help="build results/report/{report.md, summary.json, figures}")
    p.add_argument("--targets", required=True)
    p.add_argument("--fit", required=True)
    p.add_argument("--properties", required=True, help="`msdem properties --output` JSON of the potential used")
    p.add_argument("--reference", required=True)
    p.add_argument("--scenes", nargs="*", default=[], help="scene folders (with summary.json)")
    p.add_argument("--convergence", default=None)
    p.add_argument("--fit-extras", default=None, help="results/fit/fit_extras.json of `msdem fit-extras` (the Fig. 2 "
                   "and held-out comparisons)")
    p.add_argument("--rule-times", nargs="*", default=[], help="Snakemake benchmark TSVs of the rules (their wall times)")
    p.add_argument("--stability", default=None, help="results/stability/summary.md")
    p.add_argument("--numerics", default=None, help="results/benchmarks/stability.json")
    p.add_argument("--time-vs-error", default=None,
                   help="time_vs_error.json of benchmarks/time_vs_error.py, included when given")
    p.add_argument("--pareto", default=None, help="results/fit/pareto.json (the trade-off front of the fit section)")
    p.add_argument("--outdir", required=True)
    p.add_argument("--threads", type=int, default=1, help="processes drawing figures (the waves' beside the rest)")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("regress", help="compare a summary.json with a baseline (CI regression report)")
    p.add_argument("summary", help="results/report/summary.json of the CI pipeline")
    p.add_argument("baseline", help="tests/regression/baseline.json (with --exact: another run's summary.json)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--update", action="store_true",
                      help="rewrite the baseline's values from this summary (keeping its tolerances) "
                      "instead of comparing")
    mode.add_argument("--exact", action="store_true",
                      help="BASELINE is another run's summary.json: every value must be equal, bit for bit (wall times "
                      "and resume steps left out); lists what differs")
    p.set_defaults(func=_cmd_regress)

    from msdem.report.docs import register as register_docs  # `msdem docs`: docs/*.md from committed JSON

    register_docs(sub)


def _cmd_report(a) -> int:
    from msdem.errors import InputError
    from msdem.report.build import build_report

    if a.threads < 1:
        raise InputError(f"report --threads {a.threads}: expected a process count >= 1")
    build_report(a.targets, a.fit, a.properties, a.reference, a.scenes, a.outdir, a.rule_times, a.convergence,
                 a.stability, a.numerics, a.time_vs_error, a.fit_extras, a.pareto, workers=a.threads)
    return 0


def _cmd_regress(args) -> int:
    from msdem.config import load_json
    from msdem.report.regress import compare, format_table, update_baseline

    summary = load_json(args.summary, "summary")
    baseline = load_json(args.baseline, "baseline")
    if args.exact:
        from msdem.report.regress import compare_exact, compared_count, format_exact

        rows, ok = compare_exact(summary, baseline)
        if rows:
            print(format_exact(rows))
        n = compared_count(summary, baseline)
        keys = ", ".join(r["key"] for r in rows)
        print(f"regression (exact): all {n} values equal" if ok else
              f"regression (exact): {len(rows)} of {n} values differ: {keys}")
        sys.stdout.flush()
        return 0 if ok else 1
    if args.update:
        values = update_baseline(summary, baseline, args.baseline)
        print(f"regression: wrote {len(values)} values from {args.summary} to {args.baseline}")
        return 0
    rows, ok = compare(summary, baseline)
    print(format_table(rows))
    moved = [r["key"] for r in rows if r["status"] != "ok"]
    print("regression: all within tolerance" if ok else f"regression: {len(moved)} moved beyond tolerance: {', '.join(moved)}")
    sys.stdout.flush()
    return 0 if ok else 1
