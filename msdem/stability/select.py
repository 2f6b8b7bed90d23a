"""Selection of the screened candidates (`msdem stability-select`).

Inputs
    candidates.json   a list of {"name": str, "potential": path to .tersoff, "loss": number}
                      (or {"candidates": [...]}); a relative `potential` is taken from the
                      working directory, else from the folder of candidates.json.
    run records       the JSON files of `stability-md` (one per run: boundary condition or hot),
                      `stability-phonons` and `transferability`, given as files or folders
                      (searched recursively for *.json; files of other kinds are skipped).
                      A record belongs to the candidate of the same `candidate` name; a record
                      whose `params` differ from the candidate's potential file is stale and
                      ignored (reported), as if missing.

Rule
    stable     = all five MD runs (xyz, xy, x, none at the screen's temperature; hot: xyz at the
                 hot temperature) "passed", the phonon record "passed" (bands real, Born
                 criteria) and the transferability hard checks "passed" (diamond lowest,
                 surface energies > 0, relaxed vacancy formation energy > 0);
                 a missing record counts as not passed.
    eligible   = stable, and loss <= L_best + max(abs_tol, rel_tol · |L_best|), L_best the lowest
                 loss among the stable candidates (default rel_tol 0.10, abs_tol 0: the fit's
                 loss is a sum of squared relative errors of targets known to a few per cent, so
                 losses within 10 % of each other fit the targets about equally well).
    winner     = the eligible candidate with the lowest transferability score (ties: lower loss).

Lazy screen (`lazy=True`, the pipeline's default `stability.lazy`): the static records (phonons,
transferability) of every candidate come first; the MD runs, ~90 % of the screen's cost, are run
only for the candidates whose verdict can change the winner (`decide`): in (score, loss) order,
the first statically passed candidate not yet run; once it is stable it wins if it is eligible
whatever the unrun candidates would give (else the unrun candidate of lowest loss, the one that
could make it ineligible, is run next). The winner is the full screen's winner by construction
(tests/test_stability.py checks it against every outcome of small random screens); a candidate
that failed statically (e.g. the paper's set: E_vac < 0) gets no MD: "not run: rejected statically".

Outputs: summary.json (every candidate, every record's verdict and key numbers, the rule, the
winner), summary.md (the same as tables: passed/failed and why), and the winner's potential
file copied (atomically) to the requested path. Without a stable candidate the summaries are
written, no potential is, and `select` reports winner None.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

from msdem.errors import InputError
from msdem.io_utils import atomic_write_json, atomic_write_text
from msdem.stability import MD_RUNS, FAILED, PASSED, SCHEMA_VERSION, UNSTABLE, params_dict, sanitize

log = logging.getLogger(__name__)

KINDS = ("stability-md", "stability-phonons", "transferability")


# ---- inputs -----------------------------------------------------------------------------------
def load_candidates(path) -> list[dict]:
    from msdem.config import load_json

    path = Path(path)
    data = load_json(path, "candidates file")
    if isinstance(data, dict):
        data = data.get("candidates")
    if not isinstance(data, list) or not data:
        raise InputError(f"{path}: expected a non-empty list of {{name, potential, loss}}")
    out, seen = [], set()
    for i, c in enumerate(data):
        where = f"{path}: [{i}]"
        if not isinstance(c, dict):
            raise InputError(f"{where}: expected an object {{name, potential, loss}}")
        for key in ("name", "potential", "loss"):
            if key not in c:
                raise InputError(f"{where}: missing key '{key}'")
        name, pot, loss = c["name"], c["potential"], c["loss"]
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}.name: expected a non-empty string")
        if name in seen:
            raise InputError(f"{where}.name: candidate '{name}' appears twice")
        seen.add(name)
        if isinstance(loss, bool) or not isinstance(loss, (int, float)) or not math.isfinite(loss):
            raise InputError(f"{where}.loss: expected a finite number, got {loss!r}")
        pot_path = Path(pot)
        if not pot_path.is_absolute() and not pot_path.exists() and (path.parent / pot_path).exists():
            pot_path = path.parent / pot_path
        out.append({"name": name, "potential": str(pot_path), "loss": float(loss)})
    return out


def collect_records(paths) -> list[tuple[Path, dict]]:
    """(file, record) for every run record under `paths` (files or folders)."""
    files: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            files.extend(sorted(p.rglob("*.json")))
        elif p.is_file():
            files.append(p)
        else:
            raise InputError(f"{p}: no such run file or folder")
    out = []
    for f in files:
        try:
            rec = json.loads(f.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{f}: not a valid JSON run record ({exc})") from None
        if isinstance(rec, dict) and rec.get("kind") in KINDS and "candidate" in rec:
            out.append((f, rec))
    return out


# ---- the rule ---------------------------------------------------------------------------------
def _slot(rec) -> str:
    return f"md:{rec.get('run', rec.get('bc'))}" if rec["kind"] == "stability-md" else rec["kind"]


def _same_params(a: dict | None, b: dict, rtol: float = 1e-12) -> bool:
    if not a:
        return False
    for k, v in b.items():
        if k == "element":
            if a.get(k) != v:
                return False
        elif k not in a or not math.isclose(float(a[k]), float(v), rel_tol=rtol, abs_tol=1e-300):
            return False
    return True


def _short(rec: dict) -> dict:
    """The verdict and the numbers worth a table cell."""
    m = rec.get("measured", {})
    out = {"status": rec.get("status"), "reasons": rec.get("reasons", [])}
    if rec["kind"] == "stability-md":
        for k in ("energy_drift_eV_atom", "atoms_lost", "atoms_detached", "fourfold_fraction_interior",
                  "rms_displacement_interior_A", "spacegroup", "md_mean_temperature_K", "wall_s"):
            if k in m:
                out[k] = m[k]
    elif rec["kind"] == "stability-phonons":
        for k in ("min_frequency_band_THz", "min_frequency_mesh_THz", "gamma_optical_THz", "gamma_optical_rel_error",
                  "verlet_dt_limit_fs", "elastic_GPa"):
            if k in m:
                out[k] = m[k]
    else:
        out["score"] = rec.get("score")
        out["warnings"] = rec.get("warnings", [])
        out["table"] = rec.get("table", [])
    return out


def _eligible_limit(best: float, rel_tol: float, abs_tol: float) -> float:
    """The highest loss eligible when `best` is the lowest stable loss."""
    return best + max(abs_tol, rel_tol * abs(best))


def decide(rows, rel_tol: float, abs_tol: float) -> tuple[str, dict | None]:
    """The lazy screen's next step from rows with `static_ok` (phonons, transferability passed),
    `md_state` ("stable", "failed" or "unknown": not run yet), `score` and `loss`:
    ("run", row) when that row's MD decides what comes next, ("winner", row or None) when the
    records decide the full screen's winner whatever the unrun MD would give."""
    possible = [r for r in rows if r["static_ok"] and r["md_state"] != "failed"]
    for r in sorted(possible, key=lambda r: (r["score"], r["loss"])):  # stable: ties keep the list order
        if r["md_state"] == "unknown":
            return "run", r
        # r is stable; eligible for sure if it is even when every unrun candidate proves stable
        if r["loss"] <= _eligible_limit(min(x["loss"] for x in possible), rel_tol, abs_tol):
            return "winner", r
        known = min(x["loss"] for x in possible if x["md_state"] == "stable")
        if r["loss"] > _eligible_limit(known, rel_tol, abs_tol):
            continue  # ineligible whatever the rest gives
        unknown = [x for x in possible if x["md_state"] == "unknown"]
        return "run", min(unknown, key=lambda x: x["loss"])  # the unrun one that could make r ineligible
    return "winner", None


def evaluate(candidates, records, rel_tol: float = 0.10, abs_tol: float = 0.0, lazy: bool = False) -> dict:
    """The summary dict (see the module docstring) from loaded candidates and (file, record) pairs.

    lazy: a candidate without any MD record was not run by the lazy screen (not "incomplete"); the
    winner comes from `decide`, and `next_md` names the candidate whose MD is needed next (None:
    the winner is decided)."""
    from msdem.stability import load_params

    if rel_tol < 0 or abs_tol < 0:
        raise InputError(f"loss tolerances must be >= 0 (got rel {rel_tol}, abs {abs_tol})")
    by_name: dict[str, dict[str, tuple[Path, dict]]] = {c["name"]: {} for c in candidates}
    stale: dict[str, list[str]] = {c["name"]: [] for c in candidates}
    unreadable: dict[str, list[str]] = {c["name"]: [] for c in candidates}
    params = {}
    for c in candidates:
        try:
            params[c["name"]] = params_dict(load_params(c["potential"]))
        except InputError as exc:
            params[c["name"]] = None
            unreadable[c["name"]].append(f"potential: {exc}")
    ignored = []
    for f, rec in records:
        name = rec["candidate"]
        if name not in by_name:
            ignored.append(str(f))
            continue
        if params[name] is not None and rec.get("params") is not None and not _same_params(rec["params"], params[name]):
            stale[name].append(f"{f}: made with other parameters than {name}'s potential file (ignored)")
            continue
        slot = _slot(rec)
        if slot in by_name[name]:
            raise InputError(f"{f}: a second {slot} record for candidate '{name}' (first: {by_name[name][slot][0]})")
        by_name[name][slot] = (f, rec)

    rows = []
    for c in candidates:
        name = c["name"]
        got = by_name[name]
        row = {**c, "md": {}, "phonons": None, "transferability": None, "reasons": list(unreadable[name]),
               "ignored_records": stale[name], "files": {}}
        static_reasons = len(row["reasons"])
        for kind in ("stability-phonons", "transferability"):
            if kind not in got or got[kind][1].get("status") != PASSED:
                static_reasons += 1
        row["static_ok"] = static_reasons == 0
        md_run = any(f"md:{bc}" in got for bc in MD_RUNS)
        for bc in MD_RUNS:
            slot = f"md:{bc}"
            if lazy and not md_run:
                why = ("not run: rejected statically (phonons or transferability failed)" if not row["static_ok"]
                       else "not run: the winner was decided without it (lazy screen)")
                row["md"][bc] = {"status": "not run", "reasons": [why]}
            elif slot in got:
                f, rec = got[slot]
                row["md"][bc] = _short(rec)
                row["files"][slot] = str(f)
                if rec.get("status") != PASSED:
                    row["reasons"] += [f"md {bc} {rec.get('status')}: {r}" for r in rec.get("reasons", [])] or \
                                      [f"md {bc}: {rec.get('status')}"]
            else:
                row["md"][bc] = {"status": "missing", "reasons": ["no record"]}
                row["reasons"].append(f"md {bc}: no record")
        for kind, key in (("stability-phonons", "phonons"), ("transferability", "transferability")):
            if kind in got:
                f, rec = got[kind]
                row[key] = _short(rec)
                row["files"][kind] = str(f)
                if rec.get("status") != PASSED:
                    row["reasons"] += [f"{key} {rec.get('status')}: {r}" for r in rec.get("reasons", [])] or \
                                      [f"{key}: {rec.get('status')}"]
            else:
                row[key] = {"status": "missing", "reasons": ["no record"]}
                row["reasons"].append(f"{key}: no record")
        md_failed = any(v["status"] not in (PASSED, "missing", "not run") for v in row["md"].values())
        row["md_state"] = ("failed" if md_failed else "unknown" if lazy and not md_run
                           else "stable" if all(v["status"] == PASSED for v in row["md"].values()) else "missing")
        row["stable"] = not row["reasons"] and row["md_state"] == "stable"
        score = (row["transferability"] or {}).get("score")
        row["score"] = _num(score)
        rows.append(row)

    stable = [r for r in rows if r["stable"]]
    best = min((r["loss"] for r in stable), default=None)
    eligible, winner, next_md = [], None, None
    if best is not None:
        limit = _eligible_limit(best, rel_tol, abs_tol)
        eligible = [r for r in stable if r["loss"] <= limit]
        if not lazy:
            winner = min(eligible, key=lambda r: (r["score"], r["loss"]))
    if lazy:
        if any(r["md_state"] == "missing" for r in rows):
            raise InputError("lazy screen: a candidate has some MD records but not all of "
                             f"{', '.join(MD_RUNS)} ({[r['name'] for r in rows if r['md_state'] == 'missing']})")
        action, row = decide(rows, rel_tol, abs_tol)
        if action == "winner":
            winner = row
        else:
            next_md = row["name"]
    for r in rows:
        if r["stable"]:
            r["verdict"] = "winner" if winner is r else ("eligible" if r in eligible else "stable, loss too high")
        elif r["md_state"] == "unknown" and r["static_ok"]:
            r["verdict"] = "MD not run (the winner was decided without it)" if next_md is None else "MD pending"
        else:
            statuses = [v["status"] for v in r["md"].values()] + [r["phonons"]["status"], r["transferability"]["status"]]
            r["verdict"] = "unstable" if UNSTABLE in statuses else ("rejected" if FAILED in statuses else "incomplete")
    return {
        "kind": "stability-summary", "schema_version": SCHEMA_VERSION,
        "rule": {"stable": "all of md xyz, xy, x, none, hot, phonons, transferability passed",
                 "eligible": "stable and loss <= best stable loss + max(abs_tol, rel_tol * |best|)",
                 "winner": "eligible with the lowest transferability score (ties: lower loss)",
                 "rel_tol": rel_tol, "abs_tol": abs_tol,
                 "screen": ("lazy: MD only where it can change the winner (the full screen's winner by "
                            "construction); stability.lazy: false runs every MD") if lazy else "full: every MD run"},
        "lazy": lazy,
        "next_md": next_md,
        "best_stable_loss": best,
        "eligible": [r["name"] for r in eligible],
        "winner": None if winner is None else winner["name"],
        "winner_potential": None if winner is None else winner["potential"],
        "ignored_records": ignored,
        "candidates": rows,
    }


def _num(v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return float("inf")
    return x if math.isfinite(x) else float("inf")


# ---- outputs ----------------------------------------------------------------------------------
def _cell(entry: dict | None) -> str:
    st = (entry or {}).get("status", "missing")
    return {PASSED: "pass", FAILED: "FAIL", UNSTABLE: "UNSTABLE"}.get(st, st)


def _f(v, fmt="{:.3g}") -> str:
    if v is None:
        return "–"
    if isinstance(v, (int, float)):
        return fmt.format(v)
    return str(v)


def summary_markdown(summary: dict) -> str:
    lines = ["# Stability screen", ""]
    w = summary["winner"]
    lines.append(f"Winner: **{w}** ({summary['winner_potential']})" if w else
                 "Winner: **none** — no candidate passed every check.")
    rule = summary["rule"]
    lines += ["", f"Rule: stable = {rule['stable']}; eligible = {rule['eligible']} (rel_tol {rule['rel_tol']}, "
              f"abs_tol {rule['abs_tol']}); winner = {rule['winner']}.", ""]
    if "screen" in rule:
        lines[-1:] = ["", f"Screen: {rule['screen']}.", ""]
    lines += ["| candidate | loss | xyz | xy | x | none | hot | phonons | transferability | score | verdict |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary["candidates"]:
        md = r["md"]
        lines.append(f"| {r['name']} | {_f(r['loss'], '{:.4g}')} | " + " | ".join(_cell(md.get(bc)) for bc in MD_RUNS)
                     + f" | {_cell(r['phonons'])} | {_cell(r['transferability'])} | {_f(r['score'])} | {r['verdict']} |")
    lines += ["", "## MD runs", "",
              "| candidate | run | status | drift eV/atom | lost | 4-fold (interior) | RMS Å | space group | T_mean K |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in summary["candidates"]:
        for bc in MD_RUNS:
            e = r["md"].get(bc, {})
            lost = e.get("atoms_lost")
            if lost is not None:
                lost = lost + (e.get("atoms_detached") or 0)
            lines.append(f"| {r['name']} | {bc} | {_cell(e)} | {_f(e.get('energy_drift_eV_atom'), '{:.2e}')} | "
                         f"{_f(lost, '{}')} | {_f(e.get('fourfold_fraction_interior'), '{:.3f}')} | "
                         f"{_f(e.get('rms_displacement_interior_A'), '{:.3f}')} | {_f(e.get('spacegroup'), '{}')} | "
                         f"{_f(e.get('md_mean_temperature_K'), '{:.0f}')} |")
    lines += ["", "## Phonons", "", "| candidate | status | min ν band THz | min ν mesh THz | Γ optical THz (exp 15.5) "
              "| Verlet dt limit fs | C11 | C12 | C44 GPa |", "|---|---|---|---|---|---|---|---|---|"]
    for r in summary["candidates"]:
        p = r["phonons"] or {}
        el = p.get("elastic_GPa", {})
        lines.append(f"| {r['name']} | {_cell(p)} | {_f(p.get('min_frequency_band_THz'), '{:.3f}')} | "
                     f"{_f(p.get('min_frequency_mesh_THz'), '{:.3f}')} | {_f(p.get('gamma_optical_THz'), '{:.2f}')} | "
                     f"{_f(p.get('verlet_dt_limit_fs'), '{:.3g}')} | "
                     f"{_f(el.get('C11'), '{:.1f}')} | {_f(el.get('C12'), '{:.1f}')} | {_f(el.get('C44'), '{:.1f}')} |")
    keys = []
    for r in summary["candidates"]:
        for row in (r["transferability"] or {}).get("table", []):
            if row["key"] not in keys:
                keys.append(row["key"])
    if keys:
        lines += ["", "## Transferability (calc / reference)", "",
                  "| candidate | " + " | ".join(keys) + " | score |", "|---|" + "---|" * (len(keys) + 1)]
        for r in summary["candidates"]:
            t = {row["key"]: row for row in (r["transferability"] or {}).get("table", [])}
            cells = [f"{_f(t[k].get('calc'))} / {_f(t[k].get('ref'))}" if k in t else "–" for k in keys]
            lines.append(f"| {r['name']} | " + " | ".join(cells) + f" | {_f(r['score'])} |")
    lines += ["", "## Why", ""]
    for r in summary["candidates"]:
        if r["reasons"]:
            lines.append(f"- **{r['name']}** ({r['verdict']}):")
            lines += [f"  - {x}" for x in r["reasons"]]
            if r.get("md_state") == "unknown":
                lines.append("  - MD not run: rejected statically (the lazy screen runs no MD for it)")
        elif r.get("md_state") == "unknown":
            lines.append(f"- **{r['name']}** ({r['verdict']}): phonons and transferability passed; its MD was not "
                         "needed (the lazy screen decided the winner without it)")
        else:
            lines.append(f"- **{r['name']}** ({r['verdict']}): every check passed")
        warn = (r["transferability"] or {}).get("warnings") or []
        lines += [f"  - warning: {x}" for x in warn]
        lines += [f"  - ignored record: {x}" for x in r.get("ignored_records", [])]
    return "\n".join(lines) + "\n"


def next_step(candidates_file, run_paths, output, rel_tol: float = 0.10, abs_tol: float = 0.0) -> dict:
    """One step of the lazy screen (`msdem stability-next`): {"next": the candidate whose MD runs are
    needed next, or None when the records decide the winner; "winner"; "md_run": candidates with MD}."""
    summary = evaluate(load_candidates(candidates_file), collect_records(run_paths), rel_tol, abs_tol, lazy=True)
    step = {"kind": "stability-step", "next": summary["next_md"], "winner": summary["winner"],
            "md_run": [r["name"] for r in summary["candidates"] if r["md_state"] in ("stable", "failed")]}
    atomic_write_json(output, step)
    return step


def select(candidates_file, run_paths, output_potential=None, summary_json=None, summary_md=None,
           rel_tol: float = 0.10, abs_tol: float = 0.0, lazy: bool = False) -> dict:
    """Evaluate, write the summaries and copy the winner; returns the summary dict.

    lazy: the records of a lazy screen (candidates without MD records were not run); refused while
    an MD run that decides the winner is missing."""
    candidates = load_candidates(candidates_file)
    summary = evaluate(candidates, collect_records(run_paths), rel_tol, abs_tol, lazy=lazy)
    if summary["next_md"] is not None:
        raise InputError(f"lazy screen incomplete: the MD runs of candidate '{summary['next_md']}' decide the "
                         "winner and have no records (run them, or `msdem stability-next` for the next step)")
    summary["candidates_file"] = str(candidates_file)
    if summary["winner"] and output_potential:
        text = Path(summary["winner_potential"]).read_text()
        atomic_write_text(output_potential, text)
        summary["output_potential"] = str(output_potential)
    if summary_json:
        atomic_write_json(summary_json, sanitize(summary))
    if summary_md:
        atomic_write_text(summary_md, summary_markdown(summary))
    return summary



def winner_properties(summary_json, run_paths, output) -> dict:
    """results/properties/best.json from the screen's own record of the winner: the exact diamond
    properties (`msdem properties`, PROPERTY_KEYS) its phonon run computed for Born's criteria from
    the .tersoff text that became the winner's potential, so JAX does not run again after the
    screen; the JSON `msdem properties <winner> --output` writes. Refused when the record's
    parameters are not the winner potential's."""
    from msdem.config import load_json
    from msdem.io_utils import atomic_write_json
    from msdem.properties import PROPERTY_KEYS, properties_record
    from msdem.stability import params_dict
    from msdem.tersoff.params import TersoffParams

    summary = load_json(summary_json, "stability summary")
    winner, potential = summary.get("winner"), summary.get("output_potential")
    if not winner or not potential:
        raise InputError(f"{summary_json}: no winner with a copied potential (output_potential): nothing to describe")
    found = [(f, r) for f, r in collect_records(run_paths)
             if r["kind"] == "stability-phonons" and r["candidate"] == winner]
    if len(found) != 1:
        raise InputError(f"{summary_json}: the winner {winner!r} has {len(found)} phonon records among the runs "
                         "given (expected 1)")
    path, rec = found[0]
    props = rec.get("measured", {}).get("diamond_properties")
    if not isinstance(props, dict) or set(props) != set(PROPERTY_KEYS):
        raise InputError(f"{path}: no diamond_properties (a record of an older stability-phonons: rerun it)")
    if rec.get("params") != params_dict(TersoffParams.from_lammps(potential)):
        raise InputError(f"{path}: its parameters are not those of the winner's potential {potential}")
    out = properties_record(props, potential)
    atomic_write_json(output, out)
    return out
