"""Transferability of a candidate: properties the fit never sees (`msdem transferability`).

All computed with the numba kernel (exact for small periodic cells), at the candidate's own
diamond a0, against the references of config/reference/silicon_transferability.yaml:

    dE_sc, dE_beta_tin, dE_bcc, dE_fcc   E/atom of simple cubic, β-tin, bcc, fcc minus diamond,
                                         each at its own relaxed volume (eV/atom). The volume is
                                         scanned over 8–30 Å³/atom and polished by Brent; β-tin
                                         (I4₁/amd, 4 atoms at (0,0,0), (½,½,½), (0,½,¼), (½,0,¾) of
                                         the a × a × c cell) also relaxes c/a within [0.40, 0.80]
                                         (diamond itself is this structure at c/a = √2, so the
                                         window keeps the search on the β-tin branch); the interior
                                         local minimum nearest c/a = 0.55 is taken. A minimum
                                         on a bound is flagged `at_bound`.
    gamma_100, gamma_111                 unrelaxed surface energies (J/m²) of bulk-terminated
                                         slabs, (E_slab − N e_bulk)/(2A): (100) cut with two
                                         dangling bonds per surface atom, (111) cut between
                                         bilayers (one per atom: the widest gap of layers).
    E_vac                                relaxed vacancy formation energy (eV) in the 216-atom cube
                                         at a0: E(N−1, relaxed) − (N−1) e_bulk; the atoms start
                                         0.02 Å off their sites (seeded) so symmetry can break.
    nu_gamma_optical                     Γ optical phonon (THz), phonopy as in phonons.py.

Hard checks (a failure rejects the candidate): diamond lowest (every dE > 0), both surface
energies > 0 and a relaxed vacancy formation energy > 0 (a crystal that gains energy by losing
atoms is no silicon: the paper's Table 2 set has E_vac ≈ −0.24 eV relaxed, +0.01 eV unrelaxed,
confirmed with LAMMPS, and is rejected; `require_positive_vacancy=False` makes it a warning). A
β-tin c/a or any volume on its search bound is a warning. The transferability score is the weighted RMS of the
relative errors (calc − ref)/ref over the entries with weight > 0; lower is better.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np

from msdem.config import schema_default
from msdem.errors import InputError
from msdem.properties import equilibrium_lattice_constant
from msdem.stability import SCHEMA_VERSION, UNSTABLE, check, finish, params_dict
from msdem.units import EV_PER_A2_TO_J_M2, EV_PER_A3_TO_GPA

log = logging.getLogger(__name__)

#: eV/Å² in J/m²: (eV/Å³ in Pa) × (1 Å in m) — derived from msdem.units

#: the held-out references: the schema's fit.manifold.reference (the walks' and the screen's one file)
DEFAULT_REFERENCE = Path(schema_default("fit.manifold.reference"))
PROPERTIES = {
    "dE_sc": ("eV/atom", "simple cubic − diamond"),
    "dE_beta_tin": ("eV/atom", "β-tin − diamond"),
    "dE_bcc": ("eV/atom", "bcc − diamond"),
    "dE_fcc": ("eV/atom", "fcc − diamond"),
    "gamma_100": ("J/m^2", "(100) surface energy, unrelaxed"),
    "gamma_111": ("J/m^2", "(111) surface energy, unrelaxed"),
    "E_vac": ("eV", "vacancy formation energy, relaxed"),
    "nu_gamma_optical": ("THz", "Γ optical phonon"),
}
#: the nonlinear entries the screen scores with a nonlinear reference (msdem.nonlinear, GPa; B′ 1)
NONLINEAR_PROPERTIES = {
    "C111": ("GPa", "third-order constant C111, relaxed"), "C112": ("GPa", "third-order constant C112, relaxed"),
    "C123": ("GPa", "third-order constant C123, relaxed"), "C144": ("GPa", "third-order constant C144, relaxed"),
    "C155": ("GPa", "third-order constant C155, relaxed"), "C456": ("GPa", "third-order constant C456, relaxed"),
    "B_prime": ("1", "pressure derivative of the bulk modulus"),
}
STRUCTURE_NAMES = {"sc": "simple cubic", "beta_tin": "β-tin", "bcc": "bcc", "fcc": "fcc"}

_CUBIC_SITES = {
    "sc": np.array([[0.0, 0.0, 0.0]]),
    "bcc": np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]]),
    "fcc": np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0]]),
}
BETA_TIN_SITES = np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.5], [0.0, 0.5, 0.25], [0.5, 0.0, 0.75]])
BETA_TIN_CA_BOUNDS = (0.40, 0.80)
VOLUME_BOUNDS_A3 = (8.0, 30.0)


# ---- references -----------------------------------------------------------------------------
def load_reference(path=DEFAULT_REFERENCE) -> dict:
    """{key: {value, unit, source, approximate, weight, ...}} from the YAML; errors name file and key."""
    from msdem.config import load_yaml

    path = Path(path)
    data = load_yaml(path, "transferability reference file")
    entries = data.get("entries")
    if not isinstance(entries, dict):
        raise InputError(f"{path}: expected a mapping `entries:` of property -> {{value, unit, source}}")
    out = {}
    for key, e in entries.items():
        if key not in PROPERTIES:
            raise InputError(f"{path}: entries.{key}: unknown property (expected one of {', '.join(PROPERTIES)})")
        if not isinstance(e, dict) or not isinstance(e.get("value"), (int, float)) or isinstance(e.get("value"), bool):
            raise InputError(f"{path}: entries.{key}.value: expected a number")
        if e.get("unit") != PROPERTIES[key][0]:
            raise InputError(f"{path}: entries.{key}.unit: {e.get('unit')!r}, expected {PROPERTIES[key][0]!r}")
        if float(e["value"]) == 0.0:
            raise InputError(f"{path}: entries.{key}.value: 0 cannot serve as a reference for a relative error")
        w = e.get("weight", 1.0)
        if not isinstance(w, (int, float)) or w < 0:
            raise InputError(f"{path}: entries.{key}.weight: expected a number >= 0, got {w!r}")
        out[key] = {**e, "value": float(e["value"]), "weight": float(w), "approximate": bool(e.get("approximate", False))}
    return out


# ---- structures -----------------------------------------------------------------------------
def _energy_per_atom(engine, frac, cell) -> float:
    """E/atom (eV) of a periodic crystal: `TersoffNumba.energy` (compute's energy bit for bit, 3.6× cheaper)."""
    cell = np.asarray(cell, float)
    return engine.energy(np.asarray(frac) @ cell, cell) / len(frac)


def relax_volume(energy_of_volume, bounds=VOLUME_BOUNDS_A3, n_grid: int = 89):
    """(V, E, at_bound): the lowest minimum of E(V) (grid scan, then bounded Brent)."""
    from scipy.optimize import minimize_scalar

    grid = np.geomspace(bounds[0], bounds[1], n_grid)
    e = np.array([energy_of_volume(v) for v in grid])
    if not np.any(np.isfinite(e)):
        return float("nan"), float("nan"), True
    k = int(np.nanargmin(e))
    if k in (0, n_grid - 1):
        return float(grid[k]), float(e[k]), True
    res = minimize_scalar(energy_of_volume, bounds=(grid[k - 1], grid[k + 1]), method="bounded",
                          options={"xatol": 1e-7})
    if res.fun <= e[k]:
        return float(res.x), float(res.fun), False
    return float(grid[k]), float(e[k]), False


def cubic_structure(params, kind: str) -> dict:
    """Relaxed simple cubic / bcc / fcc: volume per atom (Å³), a (Å), E/atom (eV)."""
    from msdem.tersoff.kernel import TersoffNumba

    sites = _CUBIC_SITES[kind]
    engine = TersoffNumba(params)

    def energy(v):
        a = (v * len(sites)) ** (1.0 / 3.0)
        return _energy_per_atom(engine, sites, a * np.eye(3))

    v, e, at_bound = relax_volume(energy)
    return {"V_A3": v, "a_A": (v * len(sites)) ** (1.0 / 3.0), "E_eV_atom": e, "at_bound": at_bound}


def beta_tin(params, ca_bounds=BETA_TIN_CA_BOUNDS) -> dict:
    """Relaxed β-tin: volume and c/a (nested bounded minimizations)."""
    from scipy.optimize import minimize_scalar

    from msdem.tersoff.kernel import TersoffNumba

    engine = TersoffNumba(params)

    def energy(v, ca):
        a = (4.0 * v / ca) ** (1.0 / 3.0)
        return _energy_per_atom(engine, BETA_TIN_SITES, np.diag([a, a, ca * a]))

    def relaxed(ca):
        return relax_volume(lambda v: energy(v, ca), n_grid=45)

    grid = np.linspace(ca_bounds[0], ca_bounds[1], 21)
    e = np.array([relaxed(ca)[1] for ca in grid])
    # the β-tin minimum is the interior local minimum nearest c/a = 0.55 (LDA ~0.55); the lowest
    # grid point can lie on the upper bound, on the slide towards diamond (c/a = √2), which is no
    # β-tin (the paper's set: 0.685 eV/atom at c/a 0.80 against its β-tin 1.398 at 0.523, LAMMPS)
    local = [i for i in range(1, len(grid) - 1) if e[i] <= e[i - 1] and e[i] <= e[i + 1]]
    k = min(local, key=lambda i: abs(grid[i] - 0.55)) if local else int(np.nanargmin(e))
    ca_at_bound = k in (0, len(grid) - 1)
    if ca_at_bound:
        ca = float(grid[k])
    else:
        res = minimize_scalar(lambda x: relaxed(x)[1], bounds=(grid[k - 1], grid[k + 1]), method="bounded",
                              options={"xatol": 1e-6})
        ca = float(res.x) if res.fun <= e[k] else float(grid[k])
    v, en, v_at_bound = relaxed(ca)
    a = (4.0 * v / ca) ** (1.0 / 3.0)
    return {"V_A3": v, "a_A": a, "c_A": ca * a, "c_over_a": ca, "E_eV_atom": en, "at_bound": bool(v_at_bound or ca_at_bound)}


# ---- surfaces -------------------------------------------------------------------------------
def lattice_block(a0: float, rows_in_conventional) -> tuple[np.ndarray, np.ndarray]:
    """Diamond positions (Å) in the periodic cell whose rows are `rows_in_conventional` × a0
    (integer combinations of fcc lattice vectors); returns (positions, cell)."""
    from msdem.crystal import DIAMOND_BASIS

    cell = a0 * np.asarray(rows_in_conventional, float)
    inv = np.linalg.inv(cell)
    n_cells = int(round(abs(np.linalg.det(cell)) / a0**3))
    reach = int(np.ceil(np.abs(np.asarray(rows_in_conventional)).sum(axis=0).max())) + 1
    rng = np.arange(-reach, reach + 1)
    grid = np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), -1).reshape(-1, 3)
    pts = (grid[:, None, :] + DIAMOND_BASIS[None, :, :]).reshape(-1, 3) * a0
    frac = pts @ inv
    keep = np.all((frac > -1e-9) & (frac < 1.0 - 1e-9), axis=1)
    pos = pts[keep]
    if len(pos) != 8 * n_cells:
        raise RuntimeError(f"internal: lattice block has {len(pos)} atoms, expected {8 * n_cells}")
    return pos, cell


#: in-plane rows and the repeat along the normal, in units of a0 (cubic axes)
SURFACE_CELLS = {
    "100": ([1, 0, 0], [0, 1, 0], [0, 0, 1]),
    "111": ([0.5, -0.5, 0], [0, 0.5, -0.5], [1, 1, 1]),
}


def surface_slab(a0: float, miller: str, repeats: int = 4) -> dict:
    """Geometry of the bulk-terminated slab, cut in the widest gap of layers: the periodic bulk
    block (pos, cell), the slab (slab, slab_cell; periodic in-plane only) and the area (Å²)."""
    u1, u2, u3 = (np.array(v, float) for v in SURFACE_CELLS[miller])
    pos, cell = lattice_block(a0, [u1, u2, repeats * u3])
    normal = np.cross(cell[0], cell[1])
    area = float(np.linalg.norm(normal))
    normal /= area
    period = float(cell[2] @ normal)
    h = np.mod(pos @ normal, period)
    levels = np.unique(np.round(h, 6))
    gaps = np.diff(np.append(levels, levels[0] + period))
    k = int(np.argmax(gaps))
    h_cut = levels[k] + 0.5 * gaps[k]
    # bring every atom into the height window [h_cut, h_cut + period) by whole repeats along cell[2]
    hh = pos @ normal
    n_rep = np.floor((hh - h_cut) / period)
    slab = pos - n_rep[:, None] * cell[2]
    slab_cell = cell.copy()
    slab_cell[2] = cell[2] * 3.0  # any non-singular third vector: that axis is not periodic
    return {"pos": pos, "cell": cell, "slab": slab, "slab_cell": slab_cell, "area_A2": area,
            "cut_gap_A": float(gaps[k]), "period_A": period}


def surface_energy(params, a0: float, miller: str, repeats: int = 4) -> dict:
    """Unrelaxed surface energy (J/m²) of a bulk-terminated slab, cut in the widest gap of layers."""
    from msdem.tersoff.kernel import TersoffNumba

    g = surface_slab(a0, miller, repeats)
    engine = TersoffNumba(params)
    e_bulk = engine.compute(g["pos"], g["cell"])[0]
    e_slab = TersoffNumba(params).compute(g["slab"], g["slab_cell"], (True, True, False))[0]
    gamma_ev_a2 = (e_slab - e_bulk) / (2.0 * g["area_A2"])
    return {"gamma_J_m2": gamma_ev_a2 * EV_PER_A2_TO_J_M2, "gamma_eV_A2": gamma_ev_a2, "natoms": len(g["pos"]),
            "area_A2": g["area_A2"], "cut_gap_A": g["cut_gap_A"], "slab_thickness_A": g["period_A"]}


# ---- vacancy --------------------------------------------------------------------------------
def vacancy_formation(params, a0: float, n_cells: int = 3, noise_A: float = 0.02, seed: int = 1,
                      fmax_eV_A: float = 1e-5) -> dict:
    """Relaxed (and unrelaxed) vacancy formation energy (eV) at fixed cell n_cells³ × a0."""
    from msdem.crystal import diamond_cell
    from msdem.properties import relax_positions
    from msdem.tersoff.kernel import TersoffNumba

    pos, cell = diamond_cell(a0, n_cells)
    n = len(pos)
    engine = TersoffNumba(params)
    e_perfect = engine.compute(pos, cell)[0]
    e_site = e_perfect / n
    vac = np.delete(pos, 0, axis=0)
    e_unrelaxed = engine.compute(vac, cell)[0]
    start = vac + noise_A * np.random.default_rng(seed).normal(size=vac.shape)
    relaxed = relax_positions(lambda x: engine.compute(x, cell)[:2], start, fmax_eV_A=fmax_eV_A, max_iter=5000)
    e_relaxed, f, _ = engine.compute(relaxed, cell)
    return {"E_vac_eV": float(e_relaxed - (n - 1) * e_site), "E_vac_unrelaxed_eV": float(e_unrelaxed - (n - 1) * e_site),
            "natoms": n, "fmax_eV_A": float(np.max(np.linalg.norm(f, axis=1))),
            "max_relaxation_A": float(np.max(np.linalg.norm(relaxed - vac, axis=1)))}


# ---- the record -----------------------------------------------------------------------------
def transferability(params, reference=None, name: str = "candidate", potential: str | None = None,
                     require_positive_vacancy: bool = True, nonlinear_reference=None, dft_sign_rule: bool = True) -> dict:
    """The JSON record of `msdem transferability` (see the module docstring). With `nonlinear_reference`
    (a YAML path, fit.manifold.nonlinear_reference) the relaxed third-order constants and B′ join the
    table and the score, and β₁₀₀ > 0 is a hard check (msdem.nonlinear.nonlinear_verdict); where the
    reference names a DFT record and `dft_sign_rule` (stability.dft_sign_rule), so is no constant against
    both it and experiment in sign (else such a constant is a warning)."""
    from msdem.stability.phonons import diamond_phonopy, gamma_optical_THz

    ref = load_reference(DEFAULT_REFERENCE if reference is None else reference)
    t0 = time.perf_counter()
    record = {
        "kind": "transferability", "schema_version": SCHEMA_VERSION, "candidate": name,
        "potential": None if potential is None else str(potential), "params": params_dict(params),
        "reference_file": str(DEFAULT_REFERENCE if reference is None else reference),
        "nonlinear_reference_file": None if not nonlinear_reference else str(nonlinear_reference),
        "require_positive_vacancy": require_positive_vacancy,
        "measured": {}, "checks": {}, "reasons": [], "warnings": [],
    }
    try:
        a0 = equilibrium_lattice_constant(params)
    except InputError as exc:
        record.update(status=UNSTABLE, reasons=[f"a0: {exc}"], score="inf")
        return record
    m = record["measured"]
    from msdem.tersoff.kernel import TersoffNumba
    from msdem.crystal import PRIM_CELL, PRIM_SITES

    e_dia = TersoffNumba(params).compute(a0 * PRIM_SITES, a0 * PRIM_CELL)[0] / 2.0
    m["diamond"] = {"a0_A": a0, "V_A3": a0**3 / 8.0, "E_eV_atom": e_dia}
    calc = {}
    if nonlinear_reference:  # read before the try: a bad reference is an input error, not a failed candidate
        from msdem.nonlinear import load_nonlinear_reference

        nl_ref = load_nonlinear_reference(nonlinear_reference)
    else:
        nl_ref = None
    try:
        structures = {k: cubic_structure(params, k) for k in ("sc", "bcc", "fcc")}
        structures["beta_tin"] = beta_tin(params)
        for k, s in structures.items():
            s["dE_eV_atom"] = s["E_eV_atom"] - e_dia
            calc[f"dE_{k}"] = s["dE_eV_atom"]
        m["structures"] = structures
        surfaces = {k: surface_energy(params, a0, k) for k in ("100", "111")}
        m["surfaces"] = surfaces
        calc["gamma_100"] = surfaces["100"]["gamma_J_m2"]
        calc["gamma_111"] = surfaces["111"]["gamma_J_m2"]
        m["vacancy"] = vacancy_formation(params, a0)
        calc["E_vac"] = m["vacancy"]["E_vac_eV"]
        calc["nu_gamma_optical"] = gamma_optical_THz(diamond_phonopy(params, a0, supercell=2))
        m["gamma_optical_THz"] = calc["nu_gamma_optical"]
        if nonlinear_reference:
            from msdem.nonlinear import elastic_constants_fast, nonlinear_values

            m["nonlinear"] = elastic_constants_fast(params, a0)
            calc.update({k: m["nonlinear"][k] for k in NONLINEAR_PROPERTIES})
            curve_keys = [k for k, r in nl_ref["entries"].items() if "direction" in r]
            m["curves"] = nonlinear_values(params, a0, curve_keys) if curve_keys else {}
            calc.update(m["curves"])
    except Exception as exc:  # noqa: BLE001 - a broken candidate must not stop the screen
        record.update(status=UNSTABLE, reasons=[f"transferability calculation failed: {type(exc).__name__}: {exc}"])
        record["score"] = "inf"
        return record

    # the table against the references, and the score
    rows, num, den = [], 0.0, 0.0
    properties = dict(PROPERTIES)
    scored = dict(ref)
    if nl_ref:
        properties.update(NONLINEAR_PROPERTIES)
        for k, r in nl_ref["entries"].items():
            if "direction" in r:  # a point of the DFT record's uniaxial curve
                properties[k] = ("GPa", f"[{r['direction']}] uniaxial strain {r['strain']:+.3f}: sigma_nn - M eps "
                                        "(the nonlinear part)")
                scored[k] = {**r, "approximate": False, "source": nl_ref["dft"]["source"],
                             "method": "DFT (static lattice)"}
            else:
                scored[k] = {**r, "approximate": False, "source": nl_ref["experiment"].get("source"),
                             "method": "experiment (room temperature)"}
        if nl_ref.get("curves_missing"):
            record["warnings"].append(f"the DFT record has no uniaxial curve along {', '.join(nl_ref['curves_missing'])}"
                                      ": not in the score")
        if not dft_sign_rule:
            nl_ref.pop("dft", None)
    for key, (unit, what) in properties.items():
        r = scored.get(key)
        value = calc.get(key)
        row = {"key": key, "description": what, "unit": unit, "calc": value}
        if r is not None:
            scale = r.get("scale", abs(r["value"]))
            rel = (value - r["value"]) / scale if value is not None and math.isfinite(value) else float("inf")
            row.update(ref=r["value"], rel_error=rel, scale=scale, approximate=r["approximate"], weight=r["weight"],
                       source=" ".join(str(r.get("source", "")).split()), method=r.get("method"))
            if r["weight"] > 0:
                num += (r["weight"] * rel) ** 2
                den += r["weight"] ** 2
        rows.append(row)
    score = math.sqrt(num / den) if den > 0 else float("nan")
    record["table"] = [{k: _clean(v) for k, v in row.items()} for row in rows]
    record["score"] = _clean(score)
    record["score_rule"] = ("weighted RMS of (calc - ref)/scale over the reference entries with weight > 0 (scale "
                            "|ref|, or the nonlinear reference's absolute scale)")
    if nl_ref:
        from msdem.nonlinear import BOTH_REFERENCES, nonlinear_verdict

        beta = m["nonlinear"]["beta_100"]
        record["checks"]["beta_100_positive"] = check(
            beta, 0.0, beta > 0.0, "[100] nonlinearity beta_100 = -(3 C11 + C111)/C11 > 0 (compressive waves steepen)")
        # "contradicts both DFT and experiment in sign" (issue 29): a rejection where the reference carries a
        # DFT record (its dft_record) and both disagree; a disagreement with experiment alone is a warning
        both = []
        for reason in nonlinear_verdict(m["nonlinear"], nl_ref):
            if BOTH_REFERENCES in reason:
                both.append(reason)
            elif not reason.startswith("beta_100"):
                note = ("DFT agrees in sign" if nl_ref.get("dft")
                        else "experiment only: no DFT nonlinear reference to confirm it")
                record["warnings"].append(f"{reason} ({note})")
        if nl_ref.get("dft"):
            record["checks"]["toec_signs"] = check(len(both), 0, not both, "no third-order constant contradicts both "
                                                   "DFT and experiment in sign: " + ("; ".join(both) or "none does"))

    # hard checks
    low_key = min(("sc", "beta_tin", "bcc", "fcc"), key=lambda k: calc[f"dE_{k}"])
    low = calc[f"dE_{low_key}"]
    rule = (f"every other structure above diamond (closest: {STRUCTURE_NAMES[low_key]}; dE in eV/atom)" if low > 0.0
            else f"{STRUCTURE_NAMES[low_key]} lies below diamond (dE = E_{low_key} - E_diamond must be > 0, eV/atom)")
    record["checks"]["diamond_lowest"] = check(low, 0.0, low > 0.0, rule, structure=STRUCTURE_NAMES[low_key])
    for key in ("gamma_100", "gamma_111"):
        record["checks"][f"{key}_positive"] = check(calc[key], 0.0, calc[key] > 0.0,
                                                    f"{PROPERTIES[key][1]} > 0 (J/m^2)")
    vac_rule = "vacancy formation energy > 0 (eV)"
    if require_positive_vacancy:
        record["checks"]["vacancy_positive"] = check(calc["E_vac"], 0.0, calc["E_vac"] > 0.0, vac_rule)
    elif calc["E_vac"] <= 0.0:
        record["warnings"].append(f"E_vac = {calc['E_vac']:.4g} eV <= 0: the crystal gains energy by forming vacancies")
    for k, s in m["structures"].items():
        if s["at_bound"]:
            what = "c/a or volume" if k == "beta_tin" else "volume"
            record["warnings"].append(f"{STRUCTURE_NAMES[k]}: {what} minimum on its search bound; dE is that of the bound")
    m["wall_s"] = time.perf_counter() - t0
    return finish(record)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v
