"""Stability screen (msdem.stability): LAMMPS MD verdicts under four boundary conditions, phonons,
transferability and the selection.

Test sets: the paper's Table 2 set (must pass); `SHEAR_UNSTABLE` = Table 2 with costheta0 = +0.3,
whose diamond has C44 = -13.9 GPa (Born criterion violated; the crystal collapses in MD); and
`TOO_STIFF` = Table 2 with A and B × 1000: the same a0 and a harmonically stable lattice, but
phonons near 570 THz, so the 1 fs Verlet step is unstable and LAMMPS loses atoms or fails.
MD here is short (≤ 1000 steps); the paper-length runs are marked slow.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from msdem.properties import equilibrium_lattice_constant as diamond_a0
from msdem.stability import FAILED, PASSED, UNSTABLE, params_dict
from msdem.tersoff import PAPER_TABLE2

SHEAR_UNSTABLE = dataclasses.replace(PAPER_TABLE2, costheta0=0.3)
TOO_STIFF = dataclasses.replace(PAPER_TABLE2, A=PAPER_TABLE2.A * 1000, B=PAPER_TABLE2.B * 1000)


# ---- a0 and geometry helpers -------------------------------------------------------------------
def test_diamond_a0_is_the_zero_stress_lattice_constant():
    from msdem.crystal import PRIM_CELL, PRIM_SITES
    from msdem.tersoff.kernel import TersoffNumba

    a0 = diamond_a0(PAPER_TABLE2)
    assert abs(a0 - 5.42899) < 1e-5  # a0 = 5.4290 Å of the paper's set
    w = TersoffNumba(PAPER_TABLE2).compute(a0 * PRIM_SITES, a0 * PRIM_CELL)[2]
    assert abs(np.trace(w)) < 1e-9  # eV: no hydrostatic stress at a0


def test_no_minimum_is_an_input_error():
    from msdem.errors import InputError

    with pytest.raises(InputError, match="no bound diamond energy minimum"):
        diamond_a0(dataclasses.replace(PAPER_TABLE2, B=1e-3))  # no attraction: nothing binds


def test_coordination_interior_and_rigid_motion_on_ideal_blocks():
    from msdem.crystal import diamond_cell
    from msdem.crystal import quaternion_to_matrix
    from msdem.stability.md import _remove_rigid_motion, coordination, interior_mask

    a0 = 5.43
    pos, cell = diamond_cell(a0, 4)
    bond = math.sqrt(3) / 4 * a0
    assert np.all(coordination(pos, cell, (True, True, True), 1.2 * bond) == 4)
    free = coordination(pos, cell, (False, False, False), 1.2 * bond)
    inner = interior_mask(pos, (False, False, False), 0.5 * a0)
    assert inner.sum() == 216 and np.all(free[inner] == 4) and free.min() >= 1
    # a rigidly rotated and shifted cluster is brought back exactly
    rot = quaternion_to_matrix([0.9, 0.1, -0.3, 0.2])
    moved = (pos - pos.mean(0)) @ rot.T + pos.mean(0) + [1.0, -2.0, 0.5]
    assert np.max(np.abs(_remove_rigid_motion(pos, moved, "none") - pos)) < 1e-10
    # a rod may turn about its axis only
    c, s = math.cos(0.2), math.sin(0.2)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    rod = (pos - pos.mean(0)) @ rx.T + pos.mean(0)
    assert np.max(np.abs(_remove_rigid_motion(pos, rod, "x") - pos)) < 1e-10
    assert np.max(np.abs(_remove_rigid_motion(pos, rod, "xy") - pos)) > 0.5


# ---- MD ---------------------------------------------------------------------------------------------
@pytest.mark.lammps
@pytest.mark.parametrize("bc", ["xyz", "xy", "x", "none"])
def test_paper_set_passes_short_md_under_every_bc(bc):
    from msdem.stability.md import MDSettings, run_stability_md

    # 0.5 ps of Langevin (5 damping times: the temperature is checked), then 0.5 ps NVE
    rec = run_stability_md(PAPER_TABLE2, bc, MDSettings(steps=1000, thermalize_fraction=0.5), name="paper",
                           isolate=(bc == "xyz"))
    m = rec["measured"]
    assert rec["status"] == PASSED, rec["reasons"]
    assert abs(m["energy_drift_eV_atom"]) < 1e-4  # observed ~1e-5 over 1 ps
    assert m["atoms_lost"] == 0 and m["atoms_detached"] == 0
    assert m["fourfold_fraction_interior"] == 1.0
    assert m["rms_displacement_interior_A"] < 0.1
    # thermalized (Langevin, then NVE)
    if bc == "xyz":  # the periodic bulk is checked at the stated 300 K (fluctuation ~4 % for 512 atoms)
        assert abs(m["md_mean_temperature_K"] - 300.0) < 45.0 and rec["checks"]["temperature"]["passed"]
    else:  # free faces relax and heat the crystal: reported, not checked
        assert "temperature" not in rec["checks"] and 250 < m["md_mean_temperature_K"] < 450
    if bc == "xyz":
        assert m["spacegroup"] == 227 and m["rms_displacement_interior_A"] < 1e-4
    json.dumps(rec, allow_nan=False)  # the record is plain JSON


@pytest.mark.lammps
def test_shear_unstable_set_collapses_in_md_with_the_reasons_named():
    from msdem.stability.md import MDSettings, run_stability_md

    rec = run_stability_md(SHEAR_UNSTABLE, "none", MDSettings(steps=1000), name="bad", isolate=False)
    assert rec["status"] == FAILED
    failed = {k for k, c in rec["checks"].items() if not c["passed"]}
    assert {"fourfold_fraction", "rms_displacement"} <= failed
    assert any(r.startswith("fourfold_fraction:") for r in rec["reasons"])
    assert rec["measured"]["fourfold_fraction_interior"] < 0.5


NO_GUARD = dict(runaway_temperature_K=1e300, runaway_box_factor=1e300)  # let LAMMPS itself break down


@pytest.mark.lammps
def test_lammps_breakdown_is_reported_unstable_and_the_caller_goes_on():
    from msdem.stability.md import MDSettings, run_stability_md

    # the runaway guard (fix halt on T > 1e5 K or a box edge > 50 × its start) stops the explosion
    # (checked every step here; the screen's default, every 10 steps, may see the lost atoms first: unstable too)
    rec = run_stability_md(TOO_STIFF, "xyz", MDSettings(steps=200, runaway_every=1), name="stiff", isolate=True)
    assert rec["status"] == UNSTABLE and "exploded by step" in rec["reasons"][0]
    # without it the exploding lattice leaves the periodic box and LAMMPS loses atoms
    rec = run_stability_md(TOO_STIFF, "xyz", MDSettings(steps=200, **NO_GUARD), name="stiff", isolate=False)
    assert rec["status"] == UNSTABLE and "lost" in rec["reasons"][0]
    # the same process then runs a healthy candidate normally
    ok = run_stability_md(PAPER_TABLE2, "xyz", MDSettings(steps=100), name="paper", isolate=False)
    assert ok["status"] == PASSED


@pytest.mark.lammps
def test_lammps_exception_and_timeout_become_unstable_records():
    from msdem.stability.md import MDSettings, run_stability_md

    # free cluster without the guard: the debris flies apart and LAMMPS raises "Too many neighbor bins"
    rec = run_stability_md(TOO_STIFF, "none", MDSettings(steps=100, **NO_GUARD), name="stiff", isolate=True)
    assert rec["status"] == UNSTABLE and rec["reasons"][0].startswith("LAMMPS failed")
    rec = run_stability_md(PAPER_TABLE2, "xyz", MDSettings(steps=10000), name="paper", isolate=True, timeout_s=0.5)
    assert rec["status"] == UNSTABLE and "timed out" in rec["reasons"][0]


@pytest.mark.slow
@pytest.mark.lammps
@pytest.mark.parametrize("bc", ["xyz", "xy", "x", "none"])
def test_paper_set_passes_the_paper_length_run(bc):
    """The paper's run: 10 ps at 1 fs from 300 K (about 15 s each on 2 cores)."""
    from msdem.stability.md import run_stability_md

    rec = run_stability_md(PAPER_TABLE2, bc, name="paper")
    assert rec["status"] == PASSED, rec["reasons"]
    assert abs(rec["measured"]["energy_drift_eV_atom"]) < 1e-4


# ---- phonons ----------------------------------------------------------------------------------------
def test_gamma_optical_matches_a_direct_frozen_phonon():
    """Independent reference: the Γ optical mode of the 2-atom cell from the force on one sublattice
    displaced by ±δ (numba kernel): ω² = 2k/m, k = -dF/du."""
    from msdem.crystal import PRIM_CELL, PRIM_SITES
    from msdem.stability.phonons import diamond_phonopy, gamma_optical_THz
    from msdem.tersoff.kernel import TersoffNumba
    from msdem.units import FORCE_PER_MASS_TO_A_PER_PS2, MASS_SI_AMU

    a0 = diamond_a0(PAPER_TABLE2)
    eng = TersoffNumba(PAPER_TABLE2)
    h = 1e-4
    f = []
    for s in (h, -h):
        pos = a0 * PRIM_SITES.copy()
        pos[1, 0] += s
        f.append(eng.compute(pos, a0 * PRIM_CELL)[1][1, 0])
    k = -(f[0] - f[1]) / (2 * h)  # eV/Å²
    nu_direct = math.sqrt(2 * k / MASS_SI_AMU * FORCE_PER_MASS_TO_A_PER_PS2) / (2 * math.pi)  # THz
    nu = gamma_optical_THz(diamond_phonopy(PAPER_TABLE2, a0, supercell=2))
    assert abs(nu - nu_direct) < 1e-3 * nu_direct
    assert 17.5 < nu < 18.5  # 18.15 THz: the paper's set is 17 % above experiment (15.5 THz)


def test_paper_set_phonons_are_real():
    from msdem.stability.phonons import PhononSettings, phonon_check

    rec = phonon_check(PAPER_TABLE2, PhononSettings(born=False), name="paper")
    m = rec["measured"]
    assert rec["status"] == PASSED, rec["reasons"]
    assert m["min_frequency_band_THz"] > -1e-3 and m["min_frequency_mesh_THz"] > -1e-3
    assert abs(m["gamma_optical_THz"] - m["special_points_THz"]["Γ"][-1]) < 1e-9
    assert set(m["min_frequency_by_segment_THz"]) == {"Γ-X", "X-W", "W-K", "K-Γ", "Γ-L"}


def test_shear_unstable_set_is_rejected_by_phonons_and_born_c44():
    from msdem.stability.phonons import PhononSettings, phonon_check

    rec = phonon_check(SHEAR_UNSTABLE, PhononSettings(mesh=0), name="bad")
    assert rec["status"] == FAILED
    assert not rec["checks"]["band_real"]["passed"]
    assert rec["measured"]["min_frequency_by_segment_THz"]["Γ-X"] < -1.0  # TA branch imaginary along Δ
    assert not rec["checks"]["born_C44"]["passed"] and rec["checks"]["born_C44"]["value"] < 0
    assert any(r.startswith("born_C44: C44 > 0") for r in rec["reasons"])
    assert rec["checks"]["born_C11_minus_C12"]["passed"]


# ---- transferability ----------------------------------------------------------------------------------
def test_reference_file_loads_with_sources():
    from msdem.stability.transferability import PROPERTIES, load_reference

    ref = load_reference()
    assert set(ref) == set(PROPERTIES)
    for key, e in ref.items():
        assert e["source"] and e["unit"] == PROPERTIES[key][0], key


def test_bad_reference_file_names_the_key(tmp_path):
    from msdem.errors import InputError
    from msdem.stability.transferability import load_reference

    p = tmp_path / "r.yaml"
    p.write_text("entries:\n  dE_sc: {value: 0.3, unit: eV}\n")
    with pytest.raises(InputError, match=r"entries.dE_sc.unit"):
        load_reference(p)
    p.write_text("entries:\n  dE_hcp: {value: 0.3, unit: eV/atom}\n")
    with pytest.raises(InputError, match="dE_hcp: unknown property"):
        load_reference(p)


@pytest.mark.lammps
def test_surface_and_vacancy_energies_match_lammps():
    """Independent reference: the same slabs and the relaxed vacancy in LAMMPS (p p s boundary, CG)."""
    from msdem.lammps_runner import new_lammps, setup_tersoff
    from msdem.stability.transferability import EV_PER_A2_TO_J_M2, lattice_block, surface_energy, vacancy_formation
    from msdem.tersoff.params import TersoffParams
    from msdem.lammps_runner import potentials_dir

    t3 = TersoffParams.from_lammps(potentials_dir() / "SiCGe.tersoff", "Si(C)")
    a0 = diamond_a0(t3)

    def lmp_energy(pos, cell, pbc, relax=False):
        lmp = new_lammps()
        try:
            setup_tersoff(lmp, t3, pos, cell, pbc)
            lmp.command("minimize 0 1e-8 5000 50000" if relax else "run 0")
            return lmp.get_thermo("pe")
        finally:
            lmp.close()

    pos, cell = lattice_block(a0, [[1, 0, 0], [0, 1, 0], [0, 0, 4]])
    e_bulk = lmp_energy(pos, cell, (True, True, True))
    e_slab = lmp_energy(pos, cell, (True, True, False))  # cell boundary at z = 0: the (100) cut
    gamma_lmp = (e_slab - e_bulk) / (2 * a0 * a0) * EV_PER_A2_TO_J_M2
    ours = surface_energy(t3, a0, "100")["gamma_J_m2"]
    assert abs(ours - gamma_lmp) < 1e-6
    assert 2.0 < ours < 2.6  # T3 (100) ideal: 2.31 J/m²
    from msdem.crystal import diamond_cell

    pos, cell = diamond_cell(a0, 3)
    n = len(pos)
    e0 = lmp_energy(pos, cell, (True,) * 3)
    start = np.delete(pos, 0, 0) + 0.02 * np.random.default_rng(1).normal(size=(n - 1, 3))
    e_vac_lmp = lmp_energy(start, cell, (True,) * 3, relax=True) - (n - 1) / n * e0
    vac = vacancy_formation(t3, a0)
    assert abs(vac["E_vac_eV"] - e_vac_lmp) < 1e-4
    assert 3.0 < vac["E_vac_eV"] < 4.5


def test_paper_set_transferability_is_rejected_for_its_negative_vacancy_energy():
    from msdem.stability.transferability import transferability

    rec = transferability(PAPER_TABLE2, name="paper")
    s = rec["measured"]["structures"]
    assert all(s[k]["dE_eV_atom"] > 0 for k in s)  # diamond lowest
    assert rec["measured"]["surfaces"]["100"]["gamma_J_m2"] > 0 and rec["measured"]["surfaces"]["111"]["gamma_J_m2"] > 0
    assert math.isfinite(rec["score"]) and rec["score"] > 0
    assert {row["key"] for row in rec["table"]} >= {"dE_sc", "dE_beta_tin", "dE_bcc", "dE_fcc", "gamma_100",
                                                    "gamma_111", "E_vac", "nu_gamma_optical"}
    # the paper's set binds undercoordinated atoms almost as well as bulk ones (E_vac = -0.24 eV relaxed,
    # LAMMPS agrees, test_surface_and_vacancy_energies_match_lammps): rejected, with the reason named
    assert rec["measured"]["vacancy"]["E_vac_eV"] < 0
    assert rec["status"] == FAILED and rec["reasons"][0].startswith("vacancy_positive")
    lenient = transferability(PAPER_TABLE2, name="paper", require_positive_vacancy=False)
    assert lenient["status"] == PASSED and any("E_vac" in w for w in lenient["warnings"])


def test_tersoff_si_c_passes_the_transferability_checks():
    """A good silicon set (Tersoff's Si(C), PRB 38, 9902, as LAMMPS ships it) passes every hard check."""
    from msdem.lammps_runner import potentials_dir
    from msdem.stability.transferability import transferability
    from msdem.tersoff.params import TersoffParams

    rec = transferability(TersoffParams.from_lammps(potentials_dir() / "SiCGe.tersoff", "Si(C)"), name="SiC")
    assert rec["status"] == PASSED, rec["reasons"]
    assert 3.0 < rec["measured"]["vacancy"]["E_vac_eV"] < 4.5  # 3.7 eV relaxed (cf. DFT-LDA 3.3-3.6)
    assert rec["score"] < 0.5


# ---- selection ----------------------------------------------------------------------------------------
def _records(name, params, md=PASSED, phonons=PASSED, tr=PASSED, score=0.5, skip=()):
    out = []
    for bc in ("xyz", "xy", "x", "none", "hot"):
        if f"md:{bc}" in skip:
            continue
        st = md.get(bc, PASSED) if isinstance(md, dict) else md
        out.append({"kind": "stability-md", "candidate": name, "bc": "xyz" if bc == "hot" else bc, "run": bc,
                    "params": params_dict(params),
                    "status": st, "reasons": [] if st == PASSED else [f"fourfold_fraction: made-up failure in {bc}"],
                    "measured": {"energy_drift_eV_atom": 1e-5, "atoms_lost": 0, "atoms_detached": 0,
                                 "fourfold_fraction_interior": 1.0, "rms_displacement_interior_A": 0.01}})
    out.append({"kind": "stability-phonons", "candidate": name, "params": params_dict(params), "status": phonons,
                "reasons": [] if phonons == PASSED else ["band_real: imaginary"], "measured": {}})
    out.append({"kind": "transferability", "candidate": name, "params": params_dict(params), "status": tr,
                "reasons": [] if tr == PASSED else ["diamond_lowest: sc lies below diamond"], "score": score,
                "measured": {}, "table": [{"key": "dE_sc", "calc": 0.3, "ref": 0.3}]})
    return out


def test_selection_rule_summary_and_winner_copy(tmp_path):
    from msdem.stability.select import select

    sets = {n: dataclasses.replace(PAPER_TABLE2, A=PAPER_TABLE2.A + k) for k, n in enumerate("ABCDE")}
    cands = []
    for n, p in sets.items():
        p.write_lammps(tmp_path / f"{n}.tersoff", comment=n)
        cands.append({"name": n, "potential": f"{n}.tersoff", "loss": {"A": 1.0, "B": 1.05, "C": 2.0, "D": 0.5, "E": 0.9}[n]})
    (tmp_path / "cands.json").write_text(json.dumps(cands))
    runs = tmp_path / "runs"
    runs.mkdir()
    recs = (_records("A", sets["A"], score=0.5) + _records("B", sets["B"], score=0.2)
            + _records("C", sets["C"], score=0.1) + _records("D", sets["D"], md={"none": FAILED}, score=0.0)
            + _records("E", sets["E"], skip=("md:x",)))
    recs.append({**_records("A", sets["B"])[0], "bc": "xy", "run": "xy"})  # stale: B's numbers under A's name
    for k, r in enumerate(recs):
        (runs / f"{k:02d}_{r['candidate']}.json").write_text(json.dumps(r))
    (runs / "unrelated.json").write_text(json.dumps({"kind": "something-else"}))
    # the stale record duplicates A's xy slot but is set aside before the duplicate check
    out = select(tmp_path / "cands.json", [runs], tmp_path / "best.tersoff", tmp_path / "summary.json",
                 tmp_path / "summary.md", rel_tol=0.10, abs_tol=0.0, lazy=False)
    assert out["winner"] == "B"  # A and B within 10 % of the best stable loss 1.0; B transfers better; C too far
    assert (tmp_path / "best.tersoff").read_text() == (tmp_path / "B.tersoff").read_text()
    rows = {r["name"]: r for r in json.loads((tmp_path / "summary.json").read_text())["candidates"]}
    assert rows["D"]["verdict"] == "rejected" and "md none failed" in rows["D"]["reasons"][0]
    assert rows["E"]["verdict"] == "incomplete" and "md x: no record" in rows["E"]["reasons"]
    assert rows["C"]["verdict"] == "stable, loss too high" and rows["A"]["verdict"] == "eligible"
    assert rows["A"]["stable"] and len(rows["A"]["ignored_records"]) == 1  # the stale record is set aside
    assert "other parameters" in rows["A"]["ignored_records"][0]
    md = (tmp_path / "summary.md").read_text()
    assert "| D | 0.5 | pass | pass | pass | FAIL | pass |" in md and "made-up failure in none" in md


def test_selection_without_a_stable_candidate(tmp_path):
    from msdem.stability.select import select

    PAPER_TABLE2.write_lammps(tmp_path / "p.tersoff")
    (tmp_path / "c.json").write_text(json.dumps([{"name": "p", "potential": str(tmp_path / "p.tersoff"), "loss": 1}]))
    (tmp_path / "r.json").write_text(json.dumps(_records("p", PAPER_TABLE2, phonons=FAILED)[-2]))
    out = select(tmp_path / "c.json", [tmp_path / "r.json"], tmp_path / "best.tersoff", tmp_path / "s.json",
                 tmp_path / "s.md", rel_tol=0.0, abs_tol=1e-10, lazy=False)
    assert out["winner"] is None and not (tmp_path / "best.tersoff").exists()
    assert "Winner: **none**" in (tmp_path / "s.md").read_text()


# ---- the command line -----------------------------------------------------------------------------------
@pytest.mark.lammps
def test_cli_screen_end_to_end(tmp_path, capsys):
    from msdem.cli import main

    good = tmp_path / "paper.tersoff"
    PAPER_TABLE2.write_lammps(good)
    stiff = tmp_path / "stiff.tersoff"
    TOO_STIFF.write_lammps(stiff)
    bad = tmp_path / "garbage.tersoff"
    bad.write_text(PAPER_TABLE2.to_lammps().replace(repr(PAPER_TABLE2.A), "-1.0"))
    runs = tmp_path / "runs"
    for name, pot in (("paper", good), ("stiff", stiff)):
        for run in ("xyz", "xy", "x", "none", "hot"):
            steps = "200" if name == "paper" else "20"
            bc, temp = ("xyz", "600") if run == "hot" else (run, "300")  # plumbing only: 0.2 ps
            assert main(["stability-md", str(pot), "--bc", bc, "--run-name", run, "--temperature", temp, "--steps", steps,
                         "--thermo-every", "10", "--output", str(runs / f"{name}.{run}.json"),
                         "--no-isolate" if name == "paper" else "--timeout=120"]) == 0
    assert main(["stability-md", str(bad), "--bc", "xyz", "--output", str(runs / "garbage.xyz.json")]) == 0
    assert json.loads((runs / "garbage.xyz.json").read_text())["status"] == UNSTABLE
    assert main(["stability-phonons", str(good), "--no-born", "--mesh", "0", "--output", str(runs / "paper.ph.json")]) == 0
    # the plumbing of the screen: without the nonlinear reference (with it, the paper's C144 = −130 GPa contradicts
    # both DFT and experiment in sign, and the screen rejects the set: tests/fit/test_fit_manifold.py)
    assert main(["transferability", str(good), "--allow-negative-vacancy", "--nonlinear-reference", "",
                 "--output", str(runs / "paper.tr.json")]) == 0
    (tmp_path / "c.json").write_text(json.dumps([{"name": "paper", "potential": str(good), "loss": 0.02},
                                                 {"name": "stiff", "potential": str(stiff), "loss": 0.01}]))
    rc = main(["stability-select", "--candidates", str(tmp_path / "c.json"), "--runs", str(runs),
               "--output-potential", str(tmp_path / "best.tersoff"), "--summary", str(tmp_path / "summary.json"),
               "--no-lazy"])
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["winner"] == "paper"
    stiff_row = next(r for r in summary["candidates"] if r["name"] == "stiff")
    assert stiff_row["verdict"] == "unstable" and stiff_row["md"]["xyz"]["status"] == UNSTABLE
    assert (tmp_path / "summary.md").exists()
    assert main(["stability-md", str(tmp_path / "nope.tersoff"), "--bc", "xyz", "--output", str(runs / "n.json")]) == 2
    assert "potential file not found" in capsys.readouterr().err


@pytest.mark.lammps
def test_heldout_properties_recomputed_with_lammps_agree():
    """Independent check: LAMMPS (box/relax for the polytypes, β-tin with c/a free; CG for the vacancy;
    the same slabs) against the numba relaxations of the screen, for Tersoff's Si(C)."""
    from msdem.lammps_runner import potentials_dir
    from msdem.stability.lammps_check import lammps_heldout
    from msdem.stability.transferability import transferability
    from msdem.tersoff.params import TersoffParams

    t3 = TersoffParams.from_lammps(potentials_dir() / "SiCGe.tersoff", "Si(C)")
    lmp = lammps_heldout(t3)
    ours = {row["key"]: row["calc"] for row in transferability(t3, name="SiC")["table"]}
    for k in ("dE_sc", "dE_beta_tin", "dE_bcc", "dE_fcc", "gamma_100", "gamma_111", "E_vac"):
        assert lmp[k] == pytest.approx(ours[k], abs=1e-5), k  # 1e-12 observed: same minima, tight tolerances
    assert lmp["beta_tin_c_over_a"] == pytest.approx(0.5238, abs=1e-3)


@pytest.mark.slow
@pytest.mark.lammps
def test_hot_run_rejects_the_paper_set_and_keeps_tersoff_si_c():
    """10 ps at 1500 K (2 ps Langevin, 8 ps NVE): the paper's set loses its crystal (4-fold fraction 0.21
    after the quench, measured), Si(C) keeps it (1.0). About 5 min each on a loaded 2-core machine."""
    from msdem.lammps_runner import potentials_dir
    from msdem.stability.md import MDSettings, run_stability_md
    from msdem.tersoff.params import TersoffParams

    hot = MDSettings(temperature_K=1500.0)
    bad = run_stability_md(PAPER_TABLE2, "xyz", hot, name="paper", run_name="hot")
    assert bad["status"] == FAILED and bad["measured"]["fourfold_fraction_interior"] < 0.5
    t3 = TersoffParams.from_lammps(potentials_dir() / "SiCGe.tersoff", "Si(C)")
    good = run_stability_md(t3, "xyz", hot, name="SiC", run_name="hot")
    assert good["status"] == PASSED, good["reasons"]
    assert abs(good["measured"]["md_mean_temperature_K"] - 1500.0) < 150.0


@pytest.mark.lammps
def test_isolated_md_runs_inside_a_slurm_job_step(monkeypatch):
    """Under the Slurm executor a rule runs in a job step whose PMI variables (MpiDefault=pmi2) make MPICH's
    MPI_Init in the LAMMPS child abort ('PMI_Init returned -1', seen with PMI_FD pointing nowhere); the
    isolated child runs without them."""
    from msdem.stability.md import MDSettings, run_stability_md

    monkeypatch.setenv("PMI_FD", "999")
    monkeypatch.setenv("PMI_RANK", "0")
    monkeypatch.setenv("PMI_SIZE", "1")
    rec = run_stability_md(PAPER_TABLE2, "xyz", MDSettings(steps=100, thermalize_fraction=0.5), name="paper",
                           isolate=True)
    assert "error" not in rec.get("measured", {}) and "died" not in " ".join(rec["reasons"]), rec["reasons"]


def test_lazy_screen_picks_the_full_screens_winner_in_every_outcome(tmp_path):
    """The lazy screen (MD only where it can change the winner) against the full screen, on random
    screens: losses exact (~1e-30) or not, scores, static and MD verdicts drawn at random."""
    import random

    from msdem.stability.rule import evaluate

    rng = random.Random(5)
    sets = {n: dataclasses.replace(PAPER_TABLE2, A=PAPER_TABLE2.A + k) for k, n in enumerate("ABCD")}
    for n, p in sets.items():
        p.write_lammps(tmp_path / f"{n}.tersoff", comment=n)
    saved = 0
    for case in range(300):
        names = list(sets)[: rng.randint(1, 4)]
        cands = [{"name": n, "potential": str(tmp_path / f"{n}.tersoff"),
                  "loss": rng.choice([1e-30 * rng.random(), rng.choice([1.0, 1.05, 2.0, 0.5])])} for n in names]
        full, static, md = [], [], {}
        for c in cands:
            n = c["name"]
            recs = _records(n, sets[n], md=rng.choice([PASSED, PASSED, {"hot": FAILED}, {"none": UNSTABLE}]),
                            phonons=rng.choice([PASSED] * 4 + [FAILED]), tr=rng.choice([PASSED] * 3 + [FAILED]),
                            score=rng.choice([0.1, 0.3, 0.3, 2.6]))
            full += recs
            static += [r for r in recs if r["kind"] != "stability-md"]
            md[n] = [r for r in recs if r["kind"] == "stability-md"]
        pairs = lambda recs: [(tmp_path / f"{k}.json", r) for k, r in enumerate(recs)]  # noqa: E731
        rel, abs_ = rng.choice([(0.10, 0.0), (0.0, 1e-10)])
        expected = evaluate(cands, pairs(full), rel_tol=rel, abs_tol=abs_, lazy=False)["winner"]
        records, runs = list(static), 0
        while True:
            out = evaluate(cands, pairs(records), rel_tol=rel, abs_tol=abs_, lazy=True)
            if out["next_md"] is None:
                break
            records += md[out["next_md"]]
            runs += 1
            assert runs <= len(cands)
        assert out["winner"] == expected, (case, cands)
        saved += len(cands) - runs
        rows = {r["name"]: r for r in out["candidates"]}
        for r in rows.values():  # an MD not run is reported so, never as incomplete
            if r["md_state"] == "unknown":
                assert {v["status"] for v in r["md"].values()} == {"not run"} and r["verdict"] != "incomplete"
    assert saved > 300  # the lazy screen leaves out most MD runs


def test_lazy_select_reports_the_paper_set_as_rejected_statically_and_refuses_a_missing_decider(tmp_path):
    from msdem.errors import InputError
    from msdem.stability.select import select

    sets = {n: dataclasses.replace(PAPER_TABLE2, A=PAPER_TABLE2.A + k) for k, n in enumerate(["c0", "c1", "paper"])}
    for n, p in sets.items():
        p.write_lammps(tmp_path / f"{n}.tersoff", comment=n)
    cands = [{"name": n, "potential": f"{n}.tersoff", "loss": loss}
             for n, loss in (("c0", 1e-30), ("c1", 3e-31), ("paper", 9.9e-4))]
    (tmp_path / "c.json").write_text(json.dumps(cands))
    runs = tmp_path / "runs"
    runs.mkdir()
    recs = (_records("c0", sets["c0"], score=0.49) + _records("c1", sets["c1"], score=0.34)
            + _records("paper", sets["paper"], tr=FAILED, score=2.6))
    for k, r in enumerate(recs):
        if r["kind"] != "stability-md" or r["candidate"] == "c1":  # c1 transfers best: only its MD is needed
            (runs / f"{k:02d}.json").write_text(json.dumps(r))
    out = select(tmp_path / "c.json", [runs], tmp_path / "best.tersoff", tmp_path / "s.json", tmp_path / "s.md",
                 rel_tol=0.0, abs_tol=1e-10, lazy=True)
    assert out["winner"] == "c1" and out["lazy"]
    rows = {r["name"]: r for r in out["candidates"]}
    assert rows["paper"]["verdict"] == "rejected"
    assert rows["paper"]["md"]["hot"] == {"status": "not run",
                                          "reasons": ["not run: rejected statically (phonons or transferability failed)"]}
    assert rows["c0"]["verdict"].startswith("MD not run")
    md = (tmp_path / "s.md").read_text()
    assert "| paper | 0.00099 | not run | not run | not run | not run | not run | pass | FAIL |" in md
    assert "its MD was not needed" in md and "Screen: lazy" in md
    for f in runs.glob("*.json"):  # without c1's MD the winner is not decided: refused, naming c1
        if json.loads(f.read_text())["kind"] == "stability-md":
            f.unlink()
    with pytest.raises(InputError, match="candidate 'c1'"):
        select(tmp_path / "c.json", [runs], rel_tol=0.0, abs_tol=1e-10, lazy=True)


def test_winner_properties_are_msdem_properties_of_the_winner(tmp_path):
    """results/properties/best.json copied from the winner's phonon record (rule properties_best) is what
    `msdem properties <winner> --output` writes, its constants by the screen's eq. 16 (Richardson, numba)
    instead of JAX's exact derivatives: a0 and Ec the same to round-off, the constants within the differences'
    round-off (4 ε |E| / (h² E″) ~ 1e-8 at h = 1e-3; they agree to 3e-9 here); a record of other parameters is refused."""
    from msdem.cli import main
    from msdem.errors import InputError
    from msdem.stability.phonons import PhononSettings, phonon_check
    from msdem.stability.winner_properties import winner_properties

    pot = "config/potentials/paper_table2.tersoff"
    winner = tmp_path / "best.tersoff"
    winner.write_text(open(pot).read())
    runs = tmp_path / "runs"
    runs.mkdir()
    rec = phonon_check(PAPER_TABLE2, PhononSettings(supercell=1, mesh=0), name="cand01", potential=pot)
    (runs / "cand01.phonons.json").write_text(json.dumps(rec))
    other = phonon_check(SHEAR_UNSTABLE, PhononSettings(supercell=1, mesh=0), name="cand00")
    (runs / "cand00.phonons.json").write_text(json.dumps(other))
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"winner": "cand01", "output_potential": str(winner)}))
    got = winner_properties(summary, [runs], tmp_path / "best.json")
    assert main(["properties", str(winner), "--output", str(tmp_path / "direct.json")]) == 0
    best, direct = json.loads((tmp_path / "best.json").read_text()), json.loads((tmp_path / "direct.json").read_text())
    assert best == got and set(best) == set(direct)
    for k, v in direct.items():
        if k in ("a0", "a_eval", "Ec"):
            assert best[k] == pytest.approx(v, rel=1e-14, abs=0), k
        elif k == "potential":
            assert best[k] == v
        else:
            assert best[k] == pytest.approx(v, rel=1e-8, abs=0), k
    summary.write_text(json.dumps({"winner": "cand00", "output_potential": str(winner)}))
    with pytest.raises(InputError, match="not those of the winner's potential"):
        winner_properties(summary, [runs], tmp_path / "wrong.json")
    assert not (tmp_path / "wrong.json").exists()
