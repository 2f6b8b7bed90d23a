"""CI regression report: compare a run's summary.json with a committed baseline, with tolerances.

Baseline file: {"values": {"dotted.key": number}, "tolerances": {"dotted.key or pattern": {"rel": r} | {"abs": a}}}.
Keys name quantities of the report's summary.json; scenes by their name, never by position:
`scenes.<scene>.<quantity>` (e.g. "scenes.tension_48.nu", "scenes.plate.measured_m_s"). A tolerance key
may be an fnmatch pattern ("scenes.*.nu"); an exact key wins over a pattern. Every checked quantity
is printed; the check fails when one moved beyond its tolerance, is missing or not finite, or when
the run has a quantity that a tolerance covers but the baseline lacks (a new scene: regenerate the
baseline with `msdem regress SUMMARY BASELINE --update`).

`--exact` compares two summaries instead (a rerun, a resumed run against an uninterrupted one): every
leaf, numbers, strings and list entries included, must be equal, bit for bit; only what measures the run
rather than its result (wall times, where a scene resumed: RUN_HISTORY_KEYS) is left out.
"""

from __future__ import annotations

import datetime
import fnmatch
import math

from msdem.errors import InputError
from msdem.io_utils import atomic_write_json

DEFAULT_TOLERANCE = {"rel": 1e-6}


def scenes_by_name(summary: dict) -> dict:
    """{scene name: its results} from the report's summary (its `tension` list and `waves` by kind)."""
    if isinstance(summary.get("scenes"), dict):
        return summary["scenes"]
    out = {}
    for t in summary.get("tension") or []:
        out[t["name"]] = dict(t)
    for kind, w in (summary.get("waves") or {}).items():
        out[w.get("scene", kind)] = {"kind": kind, **w}
    return out


def quantities(summary: dict) -> dict[str, float]:
    """Every number of the summary as {dotted key: value}; scenes under `scenes.<name>.`, lists skipped."""
    flat: dict[str, float] = {}

    def walk(prefix, obj):
        if isinstance(obj, dict):
            for k, v in obj.items():
                walk(f"{prefix}{k}.", v)
        elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
            flat[prefix[:-1]] = float(obj)

    walk("", {k: v for k, v in summary.items() if k not in ("tension", "waves", "scenes")})
    walk("scenes.", scenes_by_name(summary))
    return flat


def lookup(summary: dict, dotted: str) -> float:
    """One quantity of the summary by its dotted key (KeyError when absent)."""
    return quantities(summary)[dotted]


def tolerance_for(key: str, tolerances: dict) -> dict | None:
    """The tolerance of `key`: its exact entry, else the first matching pattern, else None."""
    if key in tolerances:
        return tolerances[key]
    return next((tol for pat, tol in tolerances.items() if fnmatch.fnmatchcase(key, pat)), None)


def _check_keys(baseline: dict, where: str) -> None:
    for key in baseline.get("values", {}):
        if any(part.isdigit() for part in key.split(".")):
            raise InputError(f"{where}: values.{key}: a list position; scenes are keyed by name "
                             "(scenes.<scene>.<quantity>): regenerate with `msdem regress SUMMARY BASELINE --update`")
    for key, tol in baseline.get("tolerances", {}).items():
        if not (isinstance(tol, dict) and len(tol) == 1 and set(tol) <= {"abs", "rel"}
                and isinstance(next(iter(tol.values())), (int, float)) and next(iter(tol.values())) >= 0):
            raise InputError(f"{where}: tolerances.{key}: {tol!r} is not {{'abs': a}} or {{'rel': r}} with a >= 0")


def compare(summary: dict, baseline: dict, where: str = "baseline") -> tuple[list[dict], bool]:
    """One row per baseline value and per covered quantity the baseline lacks; ok when all pass."""
    _check_keys(baseline, where)
    flat, tolerances = quantities(summary), baseline.get("tolerances", {})
    rows, ok = [], True
    for key, ref in baseline["values"].items():
        tol = tolerance_for(key, tolerances) or DEFAULT_TOLERANCE
        val = flat.get(key)
        if val is None or not math.isfinite(val):
            rows.append({"key": key, "baseline": ref, "value": val, "tolerance": tol,
                         "status": "MISSING" if val is None else "NOT FINITE"})
            ok = False
            continue
        allowed = tol["abs"] if "abs" in tol else tol["rel"] * abs(ref)
        passed = abs(val - ref) <= allowed
        ok &= passed
        rows.append({"key": key, "baseline": ref, "value": val, "tolerance": tol, "delta": val - ref,
                     "status": "ok" if passed else "DRIFT"})
    for key, val in flat.items():
        tol = tolerance_for(key, tolerances)
        if key not in baseline["values"] and tol is not None:
            rows.append({"key": key, "baseline": None, "value": val, "tolerance": tol, "status": "NEW"})
            ok = False
    return rows, ok


def update_baseline(summary: dict, baseline: dict, path) -> dict:
    """Rewrite `path` with the summary's values of every quantity its tolerances cover."""
    _check_keys({"tolerances": baseline.get("tolerances", {})}, str(path))
    tolerances = baseline.get("tolerances", {})
    values = {k: v for k, v in quantities(summary).items() if tolerance_for(k, tolerances) is not None}
    if not values:
        raise InputError(f"{path}: no quantity of the summary is covered by the baseline's tolerances")
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    if bad:
        raise InputError(f"{path}: not finite in the summary: {', '.join(bad)}")
    out = {k: v for k, v in baseline.items() if k not in ("values", "tolerances")}
    out["updated"] = datetime.date.today().isoformat()
    out["values"], out["tolerances"] = values, tolerances
    atomic_write_json(path, out)
    return values


# what a run measures about itself, not its result: wall and CPU times, the step a scene resumed from
RUN_HISTORY_KEYS = ("*wall_s", "*wall_s.*", "*cpu_s", "setup_s", "*.setup_s", "resumed_from_step",
                    "*.resumed_from_step")


def leaves(obj, prefix: str = "") -> dict:
    """Every leaf of a JSON document as {dotted key: value}; list entries by position ("a.0.b")."""
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, list):
        items = ((str(i), v) for i, v in enumerate(obj))
    else:
        return {prefix[:-1]: obj}
    out: dict = {}
    for k, v in items:
        out.update(leaves(v, f"{prefix}{k}."))
    return out


def _same(a, b) -> bool:
    """Equal values of the same JSON type; NaN equals NaN (a result, not a drift); 1 and 1.0 differ."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def compare_exact(summary: dict, reference: dict, ignore=RUN_HISTORY_KEYS) -> tuple[list[dict], bool]:
    """Rows of the leaves that differ ("DIFFERENT"), that only the reference has ("MISSING") or only the
    summary ("NEW"), keys matching an `ignore` pattern left out; ok when there is none."""
    run, ref = leaves(summary), leaves(reference)
    skip = lambda key: any(fnmatch.fnmatchcase(key, pat) for pat in ignore)  # noqa: E731
    rows = []
    for key in sorted(set(run) | set(ref)):
        if skip(key):
            continue
        if key not in run:
            rows.append({"key": key, "reference": ref[key], "value": None, "status": "MISSING"})
        elif key not in ref:
            rows.append({"key": key, "reference": None, "value": run[key], "status": "NEW"})
        elif not _same(run[key], ref[key]):
            rows.append({"key": key, "reference": ref[key], "value": run[key], "status": "DIFFERENT"})
    return rows, not rows


def compared_count(summary: dict, reference: dict, ignore=RUN_HISTORY_KEYS) -> int:
    """How many leaves `compare_exact` compares (those of either document, `ignore` left out)."""
    keys = set(leaves(summary)) | set(leaves(reference))
    return sum(not any(fnmatch.fnmatchcase(k, pat) for pat in ignore) for k in keys)


def format_exact(rows) -> str:
    out = [f"{'quantity':48s} {'reference':>24s} {'this run':>24s}  status"]
    for r in rows:
        out.append(f"{r['key']:48s} {r['reference']!r:>24} {r['value']!r:>24}  {r['status']}")
    return "\n".join(out)


def format_table(rows) -> str:
    out = [f"{'quantity':40s} {'baseline':>14s} {'this run':>14s} {'delta':>12s} {'tolerance':>14s}  status"]
    for r in rows:
        tol = r["tolerance"]
        tol_s = f"abs {tol['abs']:.3g}" if "abs" in tol else f"rel {tol['rel']:.3g}"
        ref = "—" if r["baseline"] is None else f"{r['baseline']:.6g}"
        val = "—" if r["value"] is None else f"{r['value']:.6g}"
        delta = f"{r['delta']:+.3g}" if "delta" in r else "—"
        out.append(f"{r['key']:40s} {ref:>14s} {val:>14s} {delta:>12s} {tol_s:>14s}  {r['status']}")
    return "\n".join(out)
