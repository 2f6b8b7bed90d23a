"""PySCF nonlinear references of diamond silicon: relaxed third-order constants, B′, uniaxial-strain curves.

At the settings of the DFT targets (`targets.pyscf`: functional, GTH basis and pseudopotential,
plane-wave cutoff; msdem/targets/pyscf_dft.py, its cell builder `pyscf_cell`) on the 2-atom primitive
cell, with the k-convergence discipline of the polytype record (msdem/targets/polytypes.py): every
quantity on a Γ-centred n³ Monkhorst–Pack mesh and on the (n − 2)³ check mesh, at the same geometries,
its change held to a tolerance (`k_tol`).

Each point is one KRKS SCF (FFTDF; time-reversal-reduced k-points: k and −k give complex-conjugate
blocks, so the IBZ of time reversal alone is exact and halves the mesh) followed by PySCF's analytic
stress (`pyscf.pbc.grad.krks_stress`, the Cauchy stress (1/V) ∂E/∂e, tension positive). The stress
kernel sums over the k-points it is given with equal weights; it is given the time-reversal IBZ with
occupations scaled by w_k·n_IBZ, which makes every term the full-mesh sum (each k-block's trace and
density is real and equal to its partner's). `validate_time_reversal` checks this against PySCF's own
full-mesh kernel once (a 3³ mesh, which has k/−k pairs), and the record checks the analytic stress
against a central difference of its own energies; the record keeps both.
Each SCF starts from the previous point's density matrix and is cached (one JSON per mesh, keyed by
the geometry hash of msdem.targets.cells), so a rerun recomputes nothing.

Strain, in the Voigt notation of msdem.nonlinear (Lagrangian η, engineering shears, F the
upper-triangular factor of I + 2η), the second sublattice shifted by u (reference Å) before F acts;
S = J F⁻¹ σ F⁻ᵀ the second Piola–Kirchhoff stress, S_i = C_ij η_j + ½ C_ijk η_j η_k + …:

- reference: the zero-pressure lattice constant a* of the mesh, from the Birch–Murnaghan P(V) fit of
  the equation-of-state points (the hydrostatic scan of the targets: ±max_volume_strain);
- C111, C112 from S1, S2 at η1 = ±h; C123 from S1 at η2 = η3 = ±h (S1 = 2C12 h + (C112 + C123) h²);
  no internal relaxation (normal strains keep the sublattice site symmetric);
- shears: relaxed along the first-order relaxation path u = Γ η (Kleinman: u_x = Γ η4, …), which
  holds every third derivative of the relaxed energy at the zero-stress state (msdem.nonlinear);
  Γ = −W_uη/W_uu from one point at η = 0, u = δ e_x (W_uu from its energy, W_uη from its S4).
  C144, C155 from S1 and (S2 + S3)/2 at η4 = h (even in h by the S4 axis along x, so one side);
  C456 from g6 = S6 + Γ ∂W/∂u_z at η4 = η5 = h (even by the two-fold axis along z), ∂W/∂u_z from
  energies at u_z = ±δ (the u_z η4 η5 invariant of Td makes it O(h²)); C44 (relaxed) from S4 beside;
- each constant at two steps h1 < h2 = 2 h1 (its truncation error is O(h²)): the record's value
  is the Richardson value (4 C(h1) − C(h2))/3, the step change C(h2) − C(h1) shown;
- B′: the targets' E(V) fit (msdem.targets.eos.fit_eos, Birch–Murnaghan), beside the P(V) fit of
  the stresses and the identity B′ = −(C111 + 6 C112 + 2 C123)/(9B);
- σ_nn(ε) under uniaxial strain F = I + ε n⊗n along [100] (no relaxation: the strain keeps the
  site symmetry), [111] and [110] (the sublattice shift relaxed along its symmetry-allowed line,
  u ∥ [111] and u ∥ z: a parabola through three energies, the stress interpolated to its minimum).

Energies eV, lengths Å, stresses and constants GPa.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np

from msdem.crystal import PRIM_CELL, PRIM_SITES
from msdem.errors import InputError
from msdem.io_utils import atomic_write_json
from msdem.nonlinear import DIRECTIONS, TOEC_KEYS, stretch_of_strain, strain_tensor
from msdem.targets.cells import geometry_key
from msdem.targets.eos import fit_eos, parabola_minimum
from msdem.targets.pyscf_dft import SCFCache, pyscf_cell
from msdem.units import EV_PER_A3_TO_GPA

log = logging.getLogger(__name__)

CACHE_FORMAT = 1
VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


# --------------------------------------------------------------------------- geometry and stress algebra


def strained_geometry(a_A: float, f, u_A=(0.0, 0.0, 0.0)):
    """(cell rows, positions) Å of the 2-atom cell at lattice constant a, the second site shifted by u
    (reference Å), then deformed by F."""
    f = np.asarray(f, float)
    sites = a_A * PRIM_SITES.copy()
    sites[1] += np.asarray(u_A, float)
    return (a_A * PRIM_CELL) @ f.T, sites @ f.T


def voigt(t) -> np.ndarray:
    t = np.asarray(t, float)
    return np.array([t[i, j] for i, j in VOIGT])


def stretch(v) -> np.ndarray:
    """F (upper triangular, FᵀF = I + 2η) of the Voigt Lagrangian strain v."""
    return np.asarray(stretch_of_strain(strain_tensor(np.asarray(v, float))))


def second_piola_kirchhoff(f, cauchy) -> np.ndarray:
    """S = J F⁻¹ σ F⁻ᵀ (Voigt, the units of σ): the stress conjugate to the Lagrangian strain."""
    f = np.asarray(f, float)
    finv = np.linalg.inv(f)
    return voigt(np.linalg.det(f) * finv @ np.asarray(cauchy, float) @ finv.T)


# --------------------------------------------------------------------------- PySCF


def tr_reduced_stress(mf, kpts) -> np.ndarray:
    """Cauchy stress (Hartree/Bohr³, symmetric 3 × 3) of a converged k-symmetry-adapted KRKS `mf`
    on the time-reversal IBZ `kpts`: PySCF's analytic kernel on the IBZ, occupations scaled by w_k·n."""
    from pyscf.pbc import dft
    from pyscf.pbc.grad import krks_stress

    w = np.asarray(kpts.weights_ibz, float)
    n = len(w)
    m2 = dft.KRKS(mf.cell, kpts.kpts_ibz)
    m2.xc = mf.xc
    m2.mo_coeff = list(mf.mo_coeff)
    m2.mo_energy = list(mf.mo_energy)
    m2.mo_occ = [np.asarray(o) * wk * n for o, wk in zip(mf.mo_occ, w)]
    m2.e_tot = mf.e_tot
    m2.converged = True
    s = np.asarray(krks_stress.kernel(m2.Gradients()))
    return 0.5 * (s + s.T)


class CacheMiss(KeyError):
    """A cache-only StressRunner (or a RecordReplay) was asked for an SCF its cache (record) lacks."""

    def __str__(self) -> str:  # the message, not KeyError's quoted repr
        return str(self.args[0]) if self.args else ""


class StressRunner:
    """Energy (eV, cell) and Cauchy stress (GPa) of the strained 2-atom cell at one setting and n³ mesh,
    cached per mesh; `used` maps each geometry it served to its recorded SCF wall and CPU seconds.
    cache_only: a point the cache lacks raises CacheMiss instead of running PySCF (a record from the cache alone)."""

    def __init__(self, setting: dict, n_k: int, cache_dir, conv_tol_grad: float, *, cache_only: bool = False):
        import pyscf

        self.setting, self.n_k, self.conv_tol_grad = setting, int(n_k), float(conv_tol_grad)
        self.header = {"format": CACHE_FORMAT, "pyscf": pyscf.__version__, "xc": setting["xc"],
                       "basis": setting["basis"], "pseudo": setting["pseudo"], "ke_cutoff_Ha": float(setting["ecut"]),
                       "conv_tol": setting["conv_tol"], "conv_tol_grad": self.conv_tol_grad,
                       "kmesh": [self.n_k] * 3, "kpoints": "gamma-centred MP, time-reversal IBZ",
                       "quantity": "KRKS energy + analytic stress (krks_stress)"}
        self.sigma_Ha = float(setting.get("smearing_Ha") or 0.0)
        if self.sigma_Ha > 0:  # a smeared setting's own cache file; an insulating one's header is unchanged
            self.header["occupations"] = {"smearing": "fermi", "sigma_Ha": self.sigma_Ha,
                                          "energy": "Mermin free energy E − σS (the analytic stress is its derivative)"}
        digest = hashlib.sha256(json.dumps(self.header, sort_keys=True).encode()).hexdigest()[:10]
        self.cache = SCFCache(Path(cache_dir) / f"nonlinear_k{self.n_k}_{digest}.json", self.header)
        self.used: dict = {}
        self.cache_only = bool(cache_only)
        self.n_scf, self.scf_s, self.cpu_s = 0, 0.0, 0.0
        self._dm = None

    def __call__(self, a_A: float, f, u_A, label: str) -> dict:
        cell_A, pos_A = strained_geometry(a_A, f, u_A)
        return self._point(geometry_key(cell_A, pos_A), cell_A, pos_A, label, full_mesh=False)

    validates_time_reversal = True  # the record's stress validation can run on this point function

    def full_mesh(self, a_A: float, f, label: str) -> dict:
        """The point (a_A, f) with PySCF's unchanged kernel on the full n³ mesh (no symmetry): the reference
        `tr_reduced_stress` is checked against; cached under `validate-full-mesh/<geometry key>`."""
        cell_A, pos_A = strained_geometry(a_A, f)
        return self._point(f"validate-full-mesh/{geometry_key(cell_A, pos_A)}", cell_A, pos_A, label, full_mesh=True)

    def _point(self, key: str, cell_A, pos_A, label: str, *, full_mesh: bool) -> dict:
        """The cached SCF of `key`, computed (and counted) when the cache lacks it."""
        rec = self.cache.get(key)
        if rec is None and self.cache_only:
            raise CacheMiss(f"k{self.n_k} {label} (geometry {key}) is not in {self.cache.path}")
        if rec is None:
            rec = self._scf(cell_A, pos_A, label, full_mesh=full_mesh)
            self.cache.put(key, rec)
            self.n_scf += 1
            self.scf_s += float(rec["wall_s"])
            self.cpu_s += float(rec["cpu_s"])
        self.used[key] = {"label": label, "wall_s": float(rec["wall_s"]), "cpu_s": float(rec["cpu_s"])}
        return {"energy_eV": rec["energy_eV"], "stress_GPa": np.asarray(rec["stress_GPa"]), "key": key,
                **({"entropy": rec["entropy"]} if "entropy" in rec else {})}

    def _scf(self, cell_A, pos_A, label, *, full_mesh: bool = False) -> dict:
        """One SCF and its stress: on the time-reversal IBZ with `tr_reduced_stress`, or (full_mesh) on the whole
        mesh with PySCF's own `get_stress`. The one place PySCF runs (tests replace it with a model)."""
        from pyscf.data.nist import BOHR, HARTREE2EV
        from pyscf.pbc import dft

        s = self.setting
        cell = pyscf_cell(cell_A, pos_A, s, ke_cutoff=float(s["ecut"]))
        if full_mesh:
            kpts = cell.make_kpts([self.n_k] * 3)
        else:
            kpts = cell.make_kpts([self.n_k] * 3, space_group_symmetry=False, time_reversal_symmetry=True)
        mf = dft.KRKS(cell, kpts)
        if self.sigma_Ha > 0:  # Fermi–Dirac occupations: the states whose gap closes under strain converge
            from pyscf.pbc.scf.smearing import smearing

            mf = smearing(mf, sigma=self.sigma_Ha, method="fermi")
        mf.xc = s["xc"]
        mf.conv_tol = s["conv_tol"]
        mf.conv_tol_grad = self.conv_tol_grad
        t0, c0 = time.perf_counter(), time.process_time()
        n_ibz = len(kpts) if full_mesh else kpts.nkpts_ibz
        dm0 = (self._dm if not full_mesh and self._dm is not None
               and np.shape(self._dm) == (n_ibz, cell.nao, cell.nao) else None)
        energy = mf.kernel(dm0)
        if not mf.converged and dm0 is not None:
            log.warning("SCF k%d %s did not converge in %d cycles from the previous density; retrying from the "
                        "atomic guess", self.n_k, label, mf.max_cycle)
            energy = mf.kernel()
        if not mf.converged and self.sigma_Ha == 0:
            log.warning("SCF k%d %s did not converge; retrying with second-order SCF", self.n_k, label)
            mf = mf.newton()
            energy = mf.kernel(mf.make_rdm1())
        if not mf.converged:
            raise RuntimeError(f"PySCF SCF did not converge: nonlinear k{self.n_k} {label}")
        t_scf = time.perf_counter() - t0
        if full_mesh:
            st = np.asarray(mf.Gradients().get_stress())
            stress = 0.5 * (st + st.T) * HARTREE2EV / BOHR**3 * EV_PER_A3_TO_GPA
        else:
            self._dm = mf.make_rdm1()
            stress = tr_reduced_stress(mf, kpts) * HARTREE2EV / BOHR**3 * EV_PER_A3_TO_GPA
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        log.info("SCF+stress k%d %s: E = %.8f eV, sigma diag %s GPa, %d cycles, %.0f s (SCF %.0f s), CPU %.0f s",
                 self.n_k, label, energy * HARTREE2EV, np.round(np.diag(stress), 4).tolist(), getattr(mf, "cycles", -1), wall, t_scf, cpu)
        extra = {}
        if self.sigma_Ha > 0:  # the free energy, whose strain derivative the stress of fractional occupations is
            extra = {"internal_energy_eV": float(energy) * HARTREE2EV, "entropy": float(mf.entropy)}
            energy = mf.e_free
        return {"label": label, "energy_eV": float(energy) * HARTREE2EV, "stress_GPa": stress.tolist(), **extra,
                "cycles": int(getattr(mf, "cycles", -1)), "nk_ibz": int(n_ibz), "wall_s": wall,
                "scf_wall_s": t_scf, "cpu_s": cpu, "cell_A": np.asarray(cell_A).tolist(),
                "positions_A": np.asarray(pos_A).tolist()}


# --------------------------------------------------------------------------- the pure workflow (any point function)


def birch_murnaghan_pressure(v, v0, b, bp):
    x = (v0 / np.asarray(v, float)) ** (1.0 / 3.0)
    return 1.5 * b * (x**7 - x**5) * (1.0 + 0.75 * (bp - 4.0) * (x * x - 1.0))


def fit_pressure_eos(volumes_A3, pressures_GPa) -> dict:
    """Third-order Birch–Murnaghan P(V) fit (V0 Å³ per atom, B GPa, B′)."""
    from scipy.optimize import curve_fit

    v = np.asarray(volumes_A3, float)
    p = np.asarray(pressures_GPa, float)
    slope = np.polyfit(v, p, 1)[0]
    guess = (float(np.interp(0.0, p[::-1], v[::-1])), float(-np.mean(v) * slope), 4.0)
    (v0, b, bp), _ = curve_fit(birch_murnaghan_pressure, v, p, p0=guess, maxfev=20000)
    resid = p - birch_murnaghan_pressure(v, v0, b, bp)
    return {"V0_A3": float(v0), "B_GPa": float(b), "B_prime": float(bp), "a0_A": float((8.0 * v0) ** (1 / 3)),
            "rms_residual_GPa": float(np.sqrt(np.mean(resid**2)))}


def zero_pressure_lattice(point, *, a_guess_A: float, bulk_guess_GPa: float, p_tol_GPa: float,
                          max_steps: int = 4) -> dict:
    """a* where P = −tr σ/3 = 0: Newton from a_guess with B (secant once two points exist)."""
    pts = []
    a = float(a_guess_A)
    for _ in range(max_steps):
        r = point(a, np.eye(3), np.zeros(3), f"reference a={a:.6f}")
        p = -float(np.trace(r["stress_GPa"])) / 3.0
        pts.append((a, p))
        if abs(p) <= p_tol_GPa:
            break
        if len(pts) >= 2:
            (a1, p1), (a2, p2) = pts[-2], pts[-1]
            bulk = -(p2 - p1) / (3.0 * np.log(a2 / a1))
        else:
            bulk = bulk_guess_GPa
        a = a * (1.0 + p / (3.0 * bulk))  # dP/d ln a = −3B
    else:
        raise RuntimeError(f"zero-pressure lattice constant not found within {p_tol_GPa} GPa: {pts}")
    return {"a0_A": a, "pressure_GPa": p, "search": [{"a_A": x, "P_GPa": y} for x, y in pts]}


def equation_of_state(point, *, a0_A: float, n_volumes: int, max_volume_strain: float) -> dict:
    """E(V) and P(V) at n_volumes volumes V0 (1 + x), x evenly in ±max_volume_strain about the zero-pressure
    a0 (its point is the reference's): the targets' Birch–Murnaghan E(V) fit (B, B′) beside the P(V) fit."""
    v_ref = a0_A**3 / 8.0
    vols = v_ref * (1.0 + max_volume_strain * np.linspace(-1.0, 1.0, n_volumes))
    e_atom, p = [], []
    for v in vols:
        a = (8.0 * v) ** (1.0 / 3.0)
        if np.isclose(v, v_ref, rtol=1e-12, atol=0):
            a = a0_A  # the reference itself, the same geometry (cache key) to the bit
        r = point(a, np.eye(3), np.zeros(3), f"eos a={a:.6f}")
        e_atom.append(r["energy_eV"] / 2.0)
        p.append(-float(np.trace(r["stress_GPa"])) / 3.0)
    e_fit = fit_eos(vols, e_atom)
    p_fit = fit_pressure_eos(vols, p)
    return {"volumes_A3": vols.tolist(), "energies_eV_atom": e_atom, "pressures_GPa": p,
            "energy_fit": {k: e_fit[k] for k in ("V0_A3", "E0_eV", "B_GPa", "B_prime", "a0_A")},
            "pressure_fit": p_fit}


def _lagrangian(point, a_A: float):
    """at(v, u, label) -> (S Voigt GPa, E eV): `point` at the stretch of Lagrangian strain v (Voigt) from a."""
    def at(v, u=(0.0, 0.0, 0.0), label=""):
        f = stretch(v)
        r = point(a_A, f, np.asarray(u, float), label)
        return second_piola_kirchhoff(f, r["stress_GPa"]), r["energy_eV"]

    return at


def _sublattice_response(at, a_A: float, d: float):
    """S and E of the unstrained cell, and Γ = −W_uη/W_uu (Å per unit η4: u_x = Γ η4) with W_uu (eV/Å⁵) from the
    energy and W_uη (eV/Å⁴) from S4 at u = d e_x: two SCFs. `at(v, u, label) -> (S Voigt GPa, E eV)`."""
    v0 = a_A**3 / 4.0
    zero6 = np.zeros(6)
    s0, e0 = at(zero6, label="reference")
    s_d, e_d = at(zero6, (d, 0.0, 0.0), f"gamma u_x={d:+.4f}")
    w_uu = 2.0 * (e_d - e0) / (d * d * v0)  # eV/Å⁵
    w_ue = (s_d[3] - s0[3]) / EV_PER_A3_TO_GPA / d  # eV/Å⁴
    if not w_uu > 0:
        raise RuntimeError(f"energy not convex in the sublattice shift at a = {a_A:.5f} Å (W_uu = {w_uu:.4g})")
    return s0, e0, -w_ue / w_uu, w_uu, w_ue


def sublattice_gamma(point, a_A: float, *, shift_A: float) -> float:
    """Γ (Å per unit η4) of `point` at lattice constant a: the first-order relaxation path u = Γ η that the
    relaxed curves start from (the same two SCFs and arithmetic as `third_order_constants`' Γ)."""
    return float(_sublattice_response(_lagrangian(point, a_A), a_A, float(shift_A))[2])


def third_order_constants(point, a_A: float, *, steps, shift_A: float) -> dict:
    """The relaxed third-order constants (and C11, C12, relaxed C44 beside) at lattice constant a from
    `point(a, F, u, label) -> {"energy_eV": cell energy, "stress_GPa": Cauchy 3 × 3}`, at each strain step
    of `steps` (two, h2 = 2 h1: Richardson), the sublattice-shift step `shift_A` (Å) for Γ and ∂W/∂u_z.
    See the module docstring for the formulas."""
    steps = [float(h) for h in steps]
    if not (len(steps) == 1 or (len(steps) == 2 and np.isclose(steps[1], 2.0 * steps[0]))) or steps[0] <= 0:
        raise InputError(f"nonlinear_references.steps: {steps}: expected two strain steps h1 > 0 and h2 = 2 h1 "
                         "(or one, for the check mesh)")
    gpa = EV_PER_A3_TO_GPA
    v0 = a_A**3 / 4.0
    at = _lagrangian(point, a_A)
    zero6 = np.zeros(6)
    d = float(shift_A)
    s0, e0, gamma, w_uu, w_ue = _sublattice_response(at, a_A, d)
    per_step = {}
    for h in steps:
        e1 = np.eye(6)[0]
        p1, e_p1 = at(h * e1, label=f"toec eta1={h:+.4f}")
        m1, _ = at(-h * e1, label=f"toec eta1={-h:+.4f}")
        e23 = np.array([0, 1.0, 1.0, 0, 0, 0])
        p23, _ = at(h * e23, label=f"toec eta23={h:+.4f}")
        m23, _ = at(-h * e23, label=f"toec eta23={-h:+.4f}")
        c = {"C11": (p1[0] - m1[0]) / (2 * h), "C12": (p1[1] - m1[1]) / (2 * h),
             "C111": (p1[0] + m1[0] - 2 * s0[0]) / h**2, "C112": (p1[1] + m1[1] - 2 * s0[1]) / h**2}
        c["C123"] = (p23[0] + m23[0] - 2 * s0[0]) / (2 * h * h) - c["C112"]
        # consistency: S2 at η2 = η3 = h is (C11 + C12) h + ½(C111 + 3 C112) h²
        c["check_C111_plus_3C112"] = (p23[1] + m23[1] - 2 * s0[1]) / h**2 - (c["C111"] + 3 * c["C112"])
        v4 = h * np.eye(6)[3]
        s4, _ = at(v4, (gamma * h, 0.0, 0.0), f"toec eta4={h:+.4f}")
        c["C44"] = (s4[3] - s0[3]) / h
        c["C144"] = 2.0 * (s4[0] - s0[0]) / h**2
        c["C155"] = (s4[1] + s4[2] - s0[1] - s0[2]) / h**2
        c["check_S2_minus_S3"] = s4[1] - s4[2]
        v45 = h * np.array([0, 0, 0, 1.0, 1.0, 0])
        u45 = np.array([gamma * h, gamma * h, 0.0])
        s45, e45 = at(v45, u45, f"toec eta45={h:+.4f}")
        _, e_up = at(v45, u45 + [0, 0, d], f"toec eta45={h:+.4f} u_z={d:+.4f}")
        _, e_dn = at(v45, u45 - [0, 0, d], f"toec eta45={h:+.4f} u_z={-d:+.4f}")
        dw_duz = (e_up - e_dn) / (2.0 * d * v0) * gpa  # GPa/Å
        c["C456"] = (s45[5] + gamma * dw_duz - s0[5]) / h**2
        c["C456_without_path_term"] = (s45[5] - s0[5]) / h**2
        c["dW_du_z_GPa_per_A"] = dw_duz
        c["u_z_relaxed_A"] = float(parabola_minimum([-d, 0.0, d], [e_dn, e45, e_up])[0])
        c["E_eta1_plus_eV"], c["S1_eta1_plus_GPa"] = e_p1, p1[0]
        per_step[f"{h:g}"] = {k: float(x) for k, x in c.items()}
    keys = ("C11", "C12", "C44", *TOEC_KEYS)
    common = {"per_step": per_step, "steps": steps, "gamma_A": float(gamma), "W_uu_eV_A5": float(w_uu),
              "W_ueta_eV_A4": float(w_ue), "reference_energy_eV": float(e0), "reference_stress_GPa": s0.tolist(),
              "reference_pressure_GPa": float(-np.mean(s0[:3]))}
    if len(steps) == 1:
        return {"values": {k: per_step[f"{steps[0]:g}"][k] for k in keys}, **common}
    h1, h2 = (f"{h:g}" for h in steps)
    values = {k: (4.0 * per_step[h1][k] - per_step[h2][k]) / 3.0 for k in keys}
    change = {k: per_step[h2][k] - per_step[h1][k] for k in keys}
    return {"values": values, "step_change": change, **common}


def shift_line(direction: str):
    """The unit line the sublattice shift may take under uniaxial strain along `direction` (site symmetry): along
    [111] for [111], along z for [110]; None for [100] (no shift)."""
    n = np.asarray(DIRECTIONS[direction], float)
    return {"100": None, "111": n / np.linalg.norm(n), "110": np.array([0.0, 0.0, 1.0])}[direction]


def uniaxial_curve(point, a_A: float, direction: str, strains, *, gamma_A: float, shift_A: float,
                   centres_A: dict | None = None) -> dict:
    """σ_nn(ε) (GPa) under F = I + ε n⊗n along `direction` ("100", "110", "111"); the sublattice shift
    relaxed where the strain has shear components in the cube frame (with smeared occupations also the
    occupations' entropy S, k_B per cell, `entropy_kB`: where the gap has closed it rises by orders of magnitude
    over the tail's): along n for [111] and along z
    for [110] (site symmetry), by a parabola through three energies centred on the first-order
    prediction u = Γ (η4, η5, η6) (or the extrapolation of the side's relaxed shifts; `centres_A` {ε: shift
    along the line, Å}: these centres instead, e.g. another mesh's relaxed shifts), the stresses interpolated to
    its minimum."""
    n = np.asarray(DIRECTIONS[direction], float)
    n = n / np.linalg.norm(n)
    line = shift_line(direction)
    out = {"strain": [], "sigma_nn_GPa": [], "sigma_cauchy_GPa": [], "u_A": [], "n_points": []}
    done: dict = {0.0: 0.0}  # ε -> relaxed shift along the line (the unstrained crystal: 0)
    # from small |ε| outwards, one side after the other: each prediction from its side's last two, and each
    # SCF's starting density from its neighbour on the same side (a +10 % density did not converge at −10 %)
    order = sorted(strains, key=lambda e: (e < 0, abs(e)))
    rows = {}
    for eps in order:
        f = np.eye(3) + eps * np.outer(n, n)
        if line is None:
            r = point(a_A, f, np.zeros(3), f"uniaxial {direction} eps={eps:+.4f}")
            rows[eps] = (np.asarray(r["stress_GPa"]), np.zeros(3), 1, r.get("entropy"))
            continue
        eta = 0.5 * (f.T @ f - np.eye(3))
        t_lin = float(gamma_A * 2.0 * np.array([eta[1, 2], eta[0, 2], eta[0, 1]]) @ line)
        side = sorted((e for e in done if e * eps > 0), key=abs)[-2:]
        if centres_A and eps in centres_A:
            centre = float(centres_A[eps])
        elif len(side) == 2:  # linear extrapolation of t(ε) from the side's last two relaxed strains
            (e1, e2), (t1, t2) = side, (done[side[0]], done[side[1]])
            centre = t2 + (t2 - t1) / (e2 - e1) * (eps - e2)
        else:
            centre = t_lin
        for attempt in range(4):
            ts = centre + shift_A * np.array([-1.0, 0.0, 1.0])
            rs = [point(a_A, f, t * line, f"uniaxial {direction} eps={eps:+.4f} t={t:+.5f}") for t in ts]
            t_star, _ = parabola_minimum(ts, [r["energy_eV"] for r in rs])
            if abs(t_star - centre) <= 0.5 * shift_A:
                break
            log.info("uniaxial %s eps=%+.3f: relaxed shift %.5f Å away from the sampled centre %.5f Å: recentring",
                     direction, eps, t_star, centre)
            centre = t_star
        else:
            raise RuntimeError(f"uniaxial {direction} eps={eps}: the sublattice shift did not settle (last {t_star:.5f} Å)")
        sig = np.zeros((3, 3))
        x = t_star - centre
        for i in range(3):
            for j in range(3):
                c = np.polynomial.polynomial.polyfit(ts - centre, [r["stress_GPa"][i][j] for r in rs], 2)
                sig[i, j] = c[0] + c[1] * x + c[2] * x * x
        done[eps] = t_star
        ent = [r.get("entropy") for r in rs]  # the occupations' entropy, the same interpolation (None: insulating)
        s_star = (None if None in ent else
                  float(np.polyval(np.polyfit(ts - centre, ent, 2), x)))
        rows[eps] = (sig, t_star * line, 3 * (attempt + 1), s_star)
    ops = _axis_symmetry(n)
    out["symmetry_spread_GPa"] = []
    for eps in strains:
        sig, u, npts, ent = rows[eps]
        out["strain"].append(float(eps))
        if ent is not None:  # smeared occupations: S (k_B per cell) well above σ's tail where the gap has closed
            out.setdefault("entropy_kB", []).append(ent)
        out["sigma_nn_GPa"].append(float(n @ sig @ n))
        out["sigma_cauchy_GPa"].append(sig.tolist())
        out["u_A"].append(np.asarray(u).tolist())
        out["n_points"].append(npts)
        out["symmetry_spread_GPa"].append(float(max(np.max(np.abs(p @ sig @ p.T - sig)) for p in ops)))
    return out


CONSISTENCY_MAX_STRAIN = 0.025
"""The curve points (|ε| at most this) held to the record's own constants' third-order model: there the
fourth-order terms are small (the [111] 6³ curve minus that model: +1.44 GPa at −10 %, +0.53 at +10 %, so about
0.02 at 2.5 % as ε³) and so are the k errors of either (C11's 6³ → 8³ change −0.37 GPa times 0.025: 0.01),
while on the paper's Tersoff set (tests) the linear law is off by 0.12-0.15 GPa along [100] and 0.23-0.27 along
[111] there, and the unrelaxed [111] curve by 0.7-1.8 GPa."""


def curve_against_constants(toec: dict, direction: str, curve: dict, *, tol_GPa: float,
                            max_strain: float = CONSISTENCY_MAX_STRAIN) -> dict:
    """A curve's points with |ε| <= max_strain against σ_nn of the record's own constants (S = C2 η + ½ C3 η η,
    msdem.nonlinear.third_order_uniaxial_stress; `toec`: the record's toec part), which the curve must follow to
    third order: a check of the curve's relaxation and of the constants at once, from SCFs that share no
    geometry. ok: every difference within tol_GPa."""
    from msdem.elasticity import cubic_stiffness_gpa, voigt_stiffness
    from msdem.nonlinear import cubic_third_order_voigt, third_order_uniaxial_stress

    c2, c3 = toec["second_order_GPa"], toec["values_GPa"]
    pts = [(e, x) for e, x in zip(curve["strain"], curve["sigma_nn_GPa"]) if abs(e) <= max_strain + 1e-12]
    model = third_order_uniaxial_stress(voigt_stiffness(cubic_stiffness_gpa(c2["C11"], c2["C12"], c2["C44"])),
                                        cubic_third_order_voigt(*(c3[k] for k in TOEC_KEYS)),
                                        DIRECTIONS[direction], [e for e, _ in pts])
    rows = {f"{e:+.4f}": {"sigma_nn_curve_GPa": x, "sigma_nn_constants_GPa": float(m), "difference_GPa": x - float(m)}
            for (e, x), m in zip(pts, model)}
    return {"max_strain": max_strain, "tol_GPa": tol_GPa, "points": rows,
            "ok": bool(rows) and all(abs(r["difference_GPa"]) <= tol_GPa for r in rows.values())}


SYMMETRY_TOL_GPA = 0.01
"""Largest |σ − P·σ·Pᵀ| (GPa) a curve point may keep under the strained crystal's symmetry (`_axis_symmetry`);
the symmetric points of the record agree to the 4 printed decimals, a broken-symmetry SCF (seen at [111] −5 %)
by 0.3 GPa."""


def _axis_symmetry(n) -> list[np.ndarray]:
    """The cube's signed permutations P with P·n = n: the strained crystal keeps them (its sublattice shift
    lies along n for [111], along z for [110]), so its stress does too, σ = P·σ·Pᵀ: a converged SCF that breaks
    one shows as the curve's `symmetry_spread_GPa`."""
    import itertools

    ops = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            p = np.zeros((3, 3))
            p[np.arange(3), perm] = signs
            if np.allclose(p @ n, n):
                ops.append(p)
    return ops


def validate_time_reversal(runner, a_A: float, *, strain: float) -> dict:
    """Once per record: the time-reversal-IBZ analytic stress (`tr_reduced_stress`) against PySCF's unchanged
    kernel on the full mesh, at η1 = `strain` on `runner`'s mesh (odd n: k/−k pairs, so the weights matter)."""
    f = stretch(strain * np.eye(6)[0])
    r = runner(a_A, f, np.zeros(3), f"validate eta1={strain:+.4f}")
    full = runner.full_mesh(a_A, f, "validate full mesh")
    return {"kmesh": [runner.n_k] * 3, "eta1": strain, "stress_tr_ibz_GPa": np.asarray(r["stress_GPa"]).tolist(),
            "stress_full_mesh_GPa": np.asarray(full["stress_GPa"]).tolist(),
            "max_abs_difference_GPa": float(np.max(np.abs(np.asarray(r["stress_GPa"]) - full["stress_GPa"]))),
            "energy_difference_eV": float(r["energy_eV"] - full["energy_eV"]),
            "points": {key: _point(runner.cache.get(key)) for key in runner.used}}


def validate_smearing(insulating, smeared, a_A: float, *, tol_GPa: float, gapped_strain: float = 0.025,
                      closed_strain: float = -0.10, h: float = 0.0025) -> dict:
    """A smeared setting checked on `smeared`'s mesh (with `insulating`, the same mesh unsmeared): where the gap is
    open ([100] uniaxial strain at `gapped_strain`) its σ_xx against the insulating one (the occupation tail's
    effect); where compression closes it ([111] at `closed_strain`) its analytic σ_nn against the central
    differences (F(ε + h) − F(ε − h))/(2 h V0) of its free energy at h and 2h, Richardson-combined (O(h⁴); F = I +
    ε n⊗n at fixed fractional sites: dF/dε = V0 σ_nn), which holds only if the stress of fractional occupations is
    the Mermin free energy's derivative. ok: both within `tol_GPa`."""
    n1 = np.array([1.0, 0.0, 0.0])
    f = np.eye(3) + gapped_strain * np.outer(n1, n1)
    label = f"smearing check 100 {gapped_strain:+.4f}"
    s_ins = float(np.asarray(insulating(a_A, f, np.zeros(3), label)["stress_GPa"])[0, 0])
    s_sm = float(np.asarray(smeared(a_A, f, np.zeros(3), label + " smeared")["stress_GPa"])[0, 0])
    n = np.ones(3) / np.sqrt(3.0)
    strains = [closed_strain + k * h for k in (-2, -1, 0, 1, 2)]
    pts = dict(zip(strains, (smeared(a_A, np.eye(3) + e * np.outer(n, n), np.zeros(3),
                                     f"smearing check 111 {e:+.4f} smeared") for e in strains)))
    analytic = float(n @ np.asarray(pts[strains[2]]["stress_GPa"]) @ n)

    def central(k):  # (F(ε + k h) − F(ε − k h)) / (2 k h V0), GPa
        return float((pts[strains[2 + k]]["energy_eV"] - pts[strains[2 - k]]["energy_eV"]) / (2 * k * h * a_A**3 / 4)
                     * EV_PER_A3_TO_GPA)

    fd_h, fd_2h = central(1), central(2)
    fd = (4.0 * fd_h - fd_2h) / 3.0
    out = {"kmesh": [smeared.n_k] * 3, "tol_GPa": tol_GPa,
           "gapped": {"direction": "100", "strain": gapped_strain, "sigma_xx_insulating_GPa": s_ins,
                      "sigma_xx_smeared_GPa": s_sm, "difference_GPa": s_sm - s_ins},
           "closed": {"direction": "111", "strain": closed_strain, "h": h, "sigma_nn_analytic_GPa": analytic,
                      "free_energy_difference_h_GPa": fd_h, "free_energy_difference_2h_GPa": fd_2h,
                      "free_energy_difference_GPa": fd, "difference_GPa": analytic - fd}}
    out["ok"] = bool(abs(out["gapped"]["difference_GPa"]) <= tol_GPa and abs(out["closed"]["difference_GPa"]) <= tol_GPa)
    out["points"] = {role: {key: _point(r.cache.get(key)) for key in r.used}  # the gapped point's geometry is in both
                     for role, r in (("insulating", insulating), ("smeared", smeared)) if hasattr(r, "cache")}
    return out


def _point(entry: dict) -> dict:
    """What the record keeps of one cached SCF: enough to replay the workflow (its energy and stress) and its cost."""
    return {k: entry[k] for k in ("label", "energy_eV", "stress_GPa", "entropy", "cycles", "wall_s", "cpu_s") if k in entry}


class RecordReplay:
    """A point function that serves a record's own points by geometry key (`points` of the record, one mesh and
    occupation setting: insulating, or smeared with width `sigma_Ha`, with the validations' points of that mesh),
    raising CacheMiss (a KeyError) for a geometry the record lacks: the record reproduces from what it holds."""

    def __init__(self, record: dict, n_k: int, sigma_Ha: float = 0.0):
        self.n_k, self.setting, self.conv_tol_grad = int(n_k), None, record["settings"]["conv_tol_grad"]
        self.sigma_Ha = float(sigma_Ha or 0.0)
        sv = record.get("stress_validation", {})
        validation = sv.get("time_reversal_vs_full_mesh")
        self.validates_time_reversal = validation is not None
        name = f"k{self.n_k}_smeared_{self.sigma_Ha:g}_Ha" if self.sigma_Ha else f"k{self.n_k}"
        self.entries = dict(record.get("points", {}).get(name, {}))
        if validation is not None and validation["kmesh"][0] == self.n_k and not self.sigma_Ha:
            self.entries.update(validation["points"])
        for sig, check in sv.get("smearing", {}).items():
            if check["kmesh"][0] == self.n_k and (not self.sigma_Ha or float(sig) == self.sigma_Ha):
                self.entries.update(check["points"]["smeared" if self.sigma_Ha else "insulating"])
        self.cache = self
        self.used: dict = {}
        self.n_scf, self.cpu_s = 0, 0.0

    def get(self, key):
        return self.entries.get(key)

    def put(self, key, rec):
        raise KeyError(f"record has no point {key}")

    def __call__(self, a_A, f, u_A, label):
        key = geometry_key(*strained_geometry(a_A, f, u_A))
        if key not in self.entries:
            raise CacheMiss(f"record has no point {label} ({key}) on k{self.n_k}")
        e = self.entries[key]
        self.used[key] = {"label": e.get("label", label), "wall_s": e["wall_s"], "cpu_s": e["cpu_s"]}
        return {"energy_eV": e["energy_eV"], "stress_GPa": np.asarray(e["stress_GPa"]), "key": key,
                **({"entropy": e["entropy"]} if "entropy" in e else {})}

    def full_mesh(self, a_A, f, label):
        key = f"validate-full-mesh/{geometry_key(*strained_geometry(a_A, f))}"
        if key not in self.entries:
            raise CacheMiss(f"record has no full-mesh point {label} ({key}) on k{self.n_k}")
        e = self.entries[key]
        self.used[key] = {"label": e.get("label", label), "wall_s": e["wall_s"], "cpu_s": e["cpu_s"]}
        return {"energy_eV": e["energy_eV"], "stress_GPa": np.asarray(e["stress_GPa"]), "key": key,
                **({"entropy": e["entropy"]} if "entropy" in e else {})}


def _k_change(main: dict, check: dict, keys) -> dict:
    return {k: float(main[k] - check[k]) for k in keys}


def _cost(*runners) -> dict:
    used = {}
    for r in runners:
        for key, u in r.used.items():
            used[(r.n_k, getattr(r, "sigma_Ha", 0.0), key)] = u  # one geometry on two settings: two SCFs
    return {"scf_used": len(used), "scf_used_wall_s": float(sum(u["wall_s"] for u in used.values())),
            "scf_used_cpu_s": float(sum(u["cpu_s"] for u in used.values())),
            "scf_computed_this_run": int(sum(r.n_scf for r in runners)),
            "cpu_s_this_run": float(sum(r.cpu_s for r in runners))}


def nonlinear_references(setting: dict, cache_dir, output, *, n_k: int, conv_tol_grad: float, steps, shift_A: float,
                         n_volumes: int, max_volume_strain: float, a_guess_A: float, bulk_guess_GPa: float,
                         p_tol_GPa: float, strains: dict, parts,
                         check_strains: dict, k_tol_GPa: float, k_tol_B_prime: float, k_tol_curve_GPa: float,
                         fine_n_k: int | None = None, experiment: dict | None = None, runner=None,
                         curve_smearing_Ha: dict | None = None, toec_n_k: int | None = None,
                         toec_fine_n_k: int | None = None) -> dict:
    """The record (written to `output` after each part, so that what is done is usable): the relaxed
    third-order constants, the equation of state and B′, the uniaxial curves, those of `parts`, each on the n³
    mesh and on the (n − 2)³ check mesh (the curves' check at `check_strains`), with the k and step changes, the
    stress validation and the cost. `fine_n_k` (> n): the constants at the step h2, and the curves at their
    check strains, also on that finer mesh, at the same a*; their change from the n³ mesh is then the k-check
    (the error of the record's own mesh, where n against n − 2 measures the coarser one's). `runner(setting, n_k, cache_dir, conv_tol_grad)` makes
    the point function (tests: a model). The settings have their defaults in the config schema
    (nonlinear_references). `curve_smearing_Ha` {direction: σ (Ha)}: that curve's points on every mesh with
    Fermi–Dirac occupations of width σ (where the strain closes the gap, insulating occupations do not converge);
    the reference, the constants, the equation of state and the other curves keep the insulating setting.
    `toec_n_k` (None: n): the constants' own mesh, with its check mesh toec_n_k − 2 and its finer mesh
    `toec_fine_n_k` (None: fine_n_k), for a quantity whose k error is slower than the curves' (C111); the
    reference a*, the equation of state and the curves stay on n. The parts run in the order of `left`, the
    costliest SCFs (the finer meshes' checks, the constants' last) at the end, so that a record stopped there has
    every value in place and names the checks it lacks."""
    runner = runner or StressRunner
    curve_smearing_Ha = {str(d): float(v) for d, v in (curve_smearing_Ha or {}).items() if v}
    bad = sorted(set(curve_smearing_Ha) - {"100", "111", "110"})
    if bad or any(v < 0 for v in curve_smearing_Ha.values()):
        raise InputError(f"nonlinear_references.curve_smearing_Ha: {curve_smearing_Ha}: expected σ >= 0 (Ha) "
                         "for directions 100, 111, 110")
    if n_k < 3:
        raise InputError(f"nonlinear_references.kmesh: {n_k}: expected >= 3 (the check mesh is n - 2)")
    if fine_n_k is not None and fine_n_k <= n_k:
        raise InputError(f"nonlinear_references.kmesh_fine: {fine_n_k}: expected above kmesh ({n_k}), or null")
    tk = n_k if toec_n_k is None else int(toec_n_k)
    tkf = fine_n_k if toec_fine_n_k is None else int(toec_fine_n_k)
    if tk < 3:
        raise InputError(f"nonlinear_references.toec_kmesh: {tk}: expected >= 3 (its check mesh is n - 2), or null")
    if tkf is not None and tkf <= tk:
        raise InputError(f"nonlinear_references.toec_kmesh_fine: {tkf}: expected above the constants' mesh "
                         f"toec_kmesh ({tk}), or null (then kmesh_fine)")
    unknown = set(parts) - {"toec", "eos", "100", "111", "110"}
    if unknown:
        raise InputError(f"nonlinear_references.parts: {sorted(unknown)}: expected toec, eos, 100, 111 or 110")
    t0 = time.perf_counter()
    made: dict = {}  # (n, σ) -> its point function: one per mesh and setting, whatever the roles it serves

    def at(n, sigma=0.0):
        if (n, sigma) not in made:
            made[(n, sigma)] = runner({**setting, "smearing_Ha": sigma} if sigma else setting, n, cache_dir,
                                      conv_tol_grad)
        return made[(n, sigma)]

    main, check = at(n_k), at(n_k - 2)
    rec: dict = {
        "method": ("msdem nonlinear-references (msdem/targets/nonlinear_dft.py): PySCF KRKS + analytic stress "
                   "(pyscf.pbc.grad.krks_stress) of the 2-atom cell, time-reversal-reduced Γ-centred k-mesh; "
                   "second Piola–Kirchhoff stress in Lagrangian strain; shears along the first-order relaxation path"),
        "settings": {"xc": setting["xc"], "basis": setting["basis"], "pseudo": setting["pseudo"],
                     "ke_cutoff_Ha": setting["ecut"], "conv_tol_Ha": setting["conv_tol"],
                     "conv_tol_grad": conv_tol_grad, "kmesh": [n_k] * 3, "kmesh_check": [n_k - 2] * 3,
                     **({"kmesh_fine": [fine_n_k] * 3} if fine_n_k else {}),
                     **({"toec_kmesh": [tk] * 3, "toec_kmesh_check": [tk - 2] * 3,
                         **({"toec_kmesh_fine": [tkf] * 3} if tkf else {})}
                        if (tk, tkf) != (n_k, fine_n_k) else {}),
                     "occupations": "insulating (KRKS, doubly occupied valence bands; no smearing)",
                     **({"curve_smearing_Ha": dict(curve_smearing_Ha)} if curve_smearing_Ha else {}),
                     **({"curve_occupations": {d: f"Fermi–Dirac smearing, σ = {v:g} Ha (the Mermin free energy and "
                                                  "its analytic stress)" for d, v in curve_smearing_Ha.items()}}
                        if curve_smearing_Ha else {}),
                     "steps": list(steps), "shift_A": shift_A, "n_volumes": n_volumes,
                     "max_volume_strain": max_volume_strain, "a_guess_A": a_guess_A,
                     "bulk_guess_GPa": bulk_guess_GPa, "p_tol_GPa": p_tol_GPa,
                     "strains": {k: list(v) for k, v in strains.items()},
                     "check_strains": {k: list(v) for k, v in check_strains.items()},
                     "k_tol_GPa": k_tol_GPa, "k_tol_B_prime": k_tol_B_prime, "k_tol_curve_GPa": k_tol_curve_GPa},
        "units": {"constants": "GPa (Brugger, Lagrangian strain)", "stress": "GPa, Cauchy unless named S",
                  "lengths": "Å", "energies": "eV"},
        "temperature": "static lattice (0 K, no zero-point motion)",
        "done": [], "left": ["reference", *(("toec_h2", "stress_energy_check", "toec_k_check", "toec", "stress_validation")
                                            if "toec" in parts else ()), *(("eos",) if "eos" in parts else ()),
                              *(("smearing_validation",) if any(d in parts for d in curve_smearing_Ha) else ()),
                              *(f"uniaxial_{d}" for d in ("100", "111", "110") if d in parts),
                              *(f"uniaxial_{d}_k_check_fine" for d in ("100", "111", "110") if d in parts and fine_n_k),
                              *(("toec_k_check_fine",) if "toec" in parts and tkf else ())],
    }
    if experiment is not None:
        rec["experiment"] = {"source": experiment["source"], "temperature_K": experiment.get("temperature_K"),
                             "note": "room temperature, adiabatic (ultrasonic): not the static-lattice DFT quantity",
                             "constants_GPa": experiment["constants_GPa"], "B_prime": experiment["B_prime"]}

    extra: list = []  # the validations' own 3³ point functions (their points are kept in stress_validation)
    curves = [d for d in ("100", "111", "110") if d in parts]
    fine = at(fine_n_k) if fine_n_k and curves else None

    def curve_runners(d):
        sigma = curve_smearing_Ha.get(d, 0.0)
        return at(n_k, sigma), at(n_k - 2, sigma), (at(fine_n_k, sigma) if fine is not None else None)

    def save(part):
        rec["done"].append(part)
        rec["left"] = [p for p in rec["left"] if p != part]
        meshes = sorted((key, r) for key, r in made.items() if r.used)  # those a part has used
        rec["cost"] = {**_cost(*made.values(), *extra), "wall_s_this_run": time.perf_counter() - t0,
                       **{f"k{n}": _cost(r) for (n, sig), r in meshes if not sig},
                       **({"validation_k3": _cost(*extra)} if extra else {}),
                       **{f"smeared_{sig:g}_Ha": _cost(*(r for (_, s), r in meshes if s == sig))
                          for sig in sorted({s for (_, s), _ in meshes if s})}}
        rec["k_converged"] = bool(all(v for k, v in rec.items() if k.startswith("k_ok_")))
        rec["points"] = {(f"k{n}_smeared_{sig:g}_Ha" if sig else f"k{n}"): {key: _point(r.cache.get(key)) for key in r.used}
                         for (n, sig), r in meshes if hasattr(r, "cache")}
        atomic_write_json(output, rec)
        log.info("nonlinear-references: %s done, %d SCFs used (%.0f CPU s)", part, rec["cost"]["scf_used"],
                 rec["cost"]["scf_used_cpu_s"])

    ref = zero_pressure_lattice(main, a_guess_A=a_guess_A, bulk_guess_GPa=bulk_guess_GPa, p_tol_GPa=p_tol_GPa)
    a_star = ref["a0_A"]
    rec["reference"] = {**ref, "from": "Newton on P = −tr σ/3 of the main mesh (the reference of every strain and "
                        "of the check mesh's points)", "p_tol_GPa": p_tol_GPa}
    save("reference")

    toec: dict = {}  # mesh n -> its constants (and Γ, which the relaxed curves of that mesh start from)

    def gamma_at(n):
        return toec[n]["gamma_A"] if n in toec else sublattice_gamma(at(n), a_star, shift_A=shift_A)

    if "toec" in parts:
        h1, h2 = (f"{h:g}" for h in steps)
        keys = ("C11", "C12", "C44", *TOEC_KEYS)
        tmain, tcheck = at(tk), at(tk - 2)
        # in the order that leaves a usable record at each save: the main mesh at h2, the check mesh at h2
        # (the k-check, like for like: a k error barely depends on the step), then h1 (the step convergence)
        toec[tk] = third_order_constants(tmain, a_star, steps=[steps[1]], shift_A=shift_A)

        def toec_record(part):
            vals = toec[tk]["values"]
            bulk = (vals["C11"] + 2 * vals["C12"]) / 3.0
            rec["toec"] = {"values_GPa": {k: vals[k] for k in TOEC_KEYS},
                           "values_are": (f"Richardson (4 C(h1) − C(h2))/3 of the main mesh, h1 = {h1}, h2 = {h2}"
                                          if "step_change" in toec[tk] else
                                          f"the main mesh at the step h2 = {h2} alone (h1 not yet computed)"),
                           "second_order_GPa": {k: vals[k] for k in ("C11", "C12", "C44")},
                           "main": toec[tk], "check": toec.get(tk - 2),
                           "B_prime_identity": -(vals["C111"] + 6 * vals["C112"] + 2 * vals["C123"]) / (9 * bulk),
                           "beta_100": -(3 * vals["C11"] + vals["C111"]) / vals["C11"]}
            if tk - 2 in toec:
                dk = _k_change(toec[tk]["per_step"][h2], toec[tk - 2]["per_step"][h2], keys)
                rec["toec"].update(k_change_GPa=dk, k_change_at_step=h2)
                rec["k_ok_toec"] = bool(all(abs(dk[k]) <= k_tol_GPa for k in keys))
            if tkf in toec:  # the finer mesh decides: its change is the error of the record's own mesh
                dkf = _k_change(toec[tkf]["per_step"][h2], toec[tk]["per_step"][h2], keys)
                rec["toec"].update(fine=toec[tkf], k_change_fine_GPa=dkf,
                                   k_check_is=(f"the {tkf}³ mesh against the {tk}³ at the step h2 = {h2}, at the "
                                               f"same a* (k_change_GPa: {tk}³ against {tk - 2}³, the coarser mesh's error)"))
                rec["k_ok_toec"] = bool(all(abs(dkf[k]) <= k_tol_GPa for k in keys))
            if "step_change" in toec[tk]:
                rec["toec"].update(step_change_GPa=toec[tk]["step_change"],
                                   truncation_estimate_GPa={k: abs(v) / 3.0 for k, v in toec[tk]["step_change"].items()})
            save(part)

        toec_record("toec_h2")
        # the analytic S1 at η1 = h1 against the energies at 0 and 2 h1 of the same mesh: a central difference,
        # its truncation C111 h1²/6 removed with the record's C111
        m, v0 = toec[tk], a_star**3 / 4.0
        f1 = stretch(steps[0] * np.eye(6)[0])
        analytic = float(second_piola_kirchhoff(f1, tmain(a_star, f1, np.zeros(3), f"toec eta1={steps[0]:+.4f}")
                                                ["stress_GPa"])[0])
        fd = (m["per_step"][h2]["E_eta1_plus_eV"] - m["reference_energy_eV"]) / (steps[1] * v0) * EV_PER_A3_TO_GPA
        trunc = m["values"]["C111"] * steps[0] ** 2 / 6.0
        rec["stress_validation"] = {
            "energy_difference": {"kmesh": [tk] * 3, "eta1": steps[0], "half_step": steps[0],
                                  "S1_analytic_GPa": analytic, "S1_energy_difference_GPa": fd,
                                  "difference_truncation_GPa": trunc,
                                  "analytic_minus_corrected_difference_GPa": analytic - (fd - trunc)}}
        save("stress_energy_check")
        toec[tk - 2] = third_order_constants(tcheck, a_star, steps=[steps[1]], shift_A=shift_A)
        toec_record("toec_k_check")
        toec[tk] = third_order_constants(tmain, a_star, steps=steps, shift_A=shift_A)
        toec_record("toec")
        if getattr(main, "validates_time_reversal", False):  # the IBZ stress against the full-mesh kernel, 3³
            extra.append(runner(setting, 3, cache_dir, conv_tol_grad))
            rec["stress_validation"]["time_reversal_vs_full_mesh"] = validate_time_reversal(
                extra[-1], a_star, strain=steps[1])
        save("stress_validation")
    if "eos" in parts:
        _eos_part(rec, main, check, a_star, n_k, n_volumes, max_volume_strain, k_tol_B_prime, save)
    if curve_smearing_Ha and any(d in parts for d in curve_smearing_Ha):  # each width checked on 3³ first (6 SCFs)
        rec.setdefault("stress_validation", {})["smearing"] = {}
        ins3 = runner(setting, 3, cache_dir, conv_tol_grad)
        extra.append(ins3)
        for sigma in sorted(set(curve_smearing_Ha.values())):
            sm3 = runner({**setting, "smearing_Ha": sigma}, 3, cache_dir, conv_tol_grad)
            extra.append(sm3)
            sv = validate_smearing(ins3, sm3, a_star, tol_GPa=k_tol_curve_GPa / 4.0)
            rec["stress_validation"]["smearing"][f"{sigma:g}"] = sv
            if not sv["ok"]:
                log.warning("smearing sigma = %g Ha: its stress is off by more than %g GPa (%s)", sigma,
                            k_tol_curve_GPa / 4.0, {k: sv[k]["difference_GPa"] for k in ("gapped", "closed")})
        save("smearing_validation")
    missed: list = []  # the first CacheMiss of a finer-mesh check (cache-only runs)

    def check_part(run) -> None:
        """One finer-mesh check: it feeds no other part, so one the cache lacks (CacheMiss) leaves the later
        ones to run; the first miss is raised once every part has run and the record is written."""
        try:
            run()
        except CacheMiss as miss:
            missed.append(miss)

    _curve_parts(rec, curve_runners, gamma_at, a_star, n_k, parts, strains, check_strains, shift_A, k_tol_curve_GPa,
                 save, check_part)

    def toec_fine():
        toec[tkf] = third_order_constants(at(tkf), a_star, steps=[steps[1]], shift_A=shift_A)
        toec_record("toec_k_check_fine")

    if "toec" in parts and tkf:  # the costliest SCFs last: a record can stop before them with every part in place
        check_part(toec_fine)
    if missed:
        raise missed[0]
    return rec


def _eos_part(rec, main, check, a_star, n_k, n_volumes, max_volume_strain, k_tol_B_prime, save) -> None:
    """The equation of state on both meshes, B′ from the targets' E(V) fit and its k change."""
    eos = {m.n_k: equation_of_state(m, a0_A=a_star, n_volumes=n_volumes, max_volume_strain=max_volume_strain)
           for m in (main, check)}
    rec["eos"] = {"main": eos[n_k], "check": eos[n_k - 2],
                  "note": "volumes about the main mesh's a*; a0 of each fit beside the reference search's"}
    bp = {"energy_fit": eos[n_k]["energy_fit"]["B_prime"], "pressure_fit": eos[n_k]["pressure_fit"]["B_prime"]}
    bp_k = {"energy_fit": bp["energy_fit"] - eos[n_k - 2]["energy_fit"]["B_prime"],
            "pressure_fit": bp["pressure_fit"] - eos[n_k - 2]["pressure_fit"]["B_prime"]}
    rec["B_prime"] = {"value": bp["energy_fit"], "from": "the targets' E(V) Birch–Murnaghan fit (ase.eos, "
                      "msdem.targets.eos.fit_eos)", **bp, "k_change": bp_k,
                      "identity_from_toec": rec.get("toec", {}).get("B_prime_identity")}
    rec["k_ok_B_prime"] = bool(abs(bp_k["energy_fit"]) <= k_tol_B_prime)
    save("eos")


def _curve_parts(rec, curve_runners, gamma_at, a_star, n_k, parts, strains, check_strains, shift_A, k_tol_curve_GPa,
                 save, check_part=lambda run: run()) -> None:
    """The uniaxial curves of `parts` on both meshes and their k changes; with the finer mesh (as for the
    constants) also its stresses at the check strains, whose change from the main mesh then decides the
    curve's k-check (the error of the record's own mesh). Every curve's two meshes come before any curve's
    finer mesh (the costliest SCFs: a record can stop there with its curves in place, `left` naming the rest).
    `curve_runners(d)`: the (main, check, fine or None) point functions of direction d; `gamma_at(n)`: Γ of the
    insulating n-mesh (the relaxed curves' first prediction of the sublattice shift); `check_part(run)` runs each
    finer-mesh check (`nonlinear_references`: one the cache lacks leaves the others)."""
    todo = [d for d in ("100", "111", "110") if d in parts]
    for d in todo:
        if d != "100" and "toec" not in parts:
            raise InputError(f"nonlinear_references.parts: {d} needs toec (its relaxation starts from Γ)")
    fine = curve_runners("100")[2]

    def gam(d, k):
        return gamma_at(k) if d != "100" else 0.0

    def change(at, other, sign):
        return {f"{e:+.4f}": sign * float(at[e] - s) for e, s in zip(other["strain"], other["sigma_nn_GPa"]) if e in at}

    for d in todo:
        main, check, _ = curve_runners(d)
        c_main = uniaxial_curve(main, a_star, d, strains[d], gamma_A=gam(d, n_k), shift_A=shift_A)
        c_chk = uniaxial_curve(check, a_star, d, check_strains[d], gamma_A=gam(d, n_k - 2), shift_A=shift_A)
        dk = change(dict(zip(c_main["strain"], c_main["sigma_nn_GPa"])), c_chk, 1.0)
        rec[f"uniaxial_{d}"] = {"main": c_main, "check": c_chk, "k_change_GPa": dk}
        if "toec" in rec:  # the small strains to third order in the record's constants (half the k tolerance)
            rec[f"uniaxial_{d}"]["against_constants"] = curve_against_constants(
                rec["toec"], d, c_main, tol_GPa=k_tol_curve_GPa / 2.0)
            if not rec[f"uniaxial_{d}"]["against_constants"]["ok"]:
                log.warning("uniaxial %s: the curve's small strains depart from the record's constants by more than "
                            "%g GPa: %s", d, k_tol_curve_GPa / 2.0, rec[f"uniaxial_{d}"]["against_constants"]["points"])
        rec[f"k_ok_uniaxial_{d}"] = bool(all(abs(v) <= k_tol_curve_GPa for v in dk.values()))
        spread = dict(zip(c_main["strain"], c_main["symmetry_spread_GPa"]))
        rec[f"uniaxial_{d}"]["asymmetric_strains"] = [e for e, v in spread.items() if v > SYMMETRY_TOL_GPA]
        if rec[f"uniaxial_{d}"]["asymmetric_strains"]:
            log.warning("uniaxial %s: the stress breaks the strained crystal's symmetry by more than %g GPa at %s "
                        "(an SCF converged to a broken-symmetry state): those strains are not scored", d,
                        SYMMETRY_TOL_GPA, rec[f"uniaxial_{d}"]["asymmetric_strains"])
        save(f"uniaxial_{d}")

    def fine_check(d):
        fine = curve_runners(d)[2]
        c_main = rec[f"uniaxial_{d}"]["main"]
        line = shift_line(d)
        centres = ({e: float(np.dot(u, line)) for e, u in zip(c_main["strain"], c_main["u_A"])}
                   if line is not None else None)  # the main mesh's relaxed shifts: the finer mesh's differ little
        c_fine = uniaxial_curve(fine, a_star, d, check_strains[d], gamma_A=gam(d, fine.n_k), shift_A=shift_A,
                                centres_A=centres)
        dkf = change(dict(zip(c_main["strain"], c_main["sigma_nn_GPa"])), c_fine, -1.0)  # the fine mesh minus the main
        rec[f"uniaxial_{d}"].update(fine=c_fine, k_change_fine_GPa=dkf,
                                    k_check_is=(f"the {fine.n_k}³ mesh against the {n_k}³ at the check strains "
                                                f"(k_change_GPa: {n_k}³ against {n_k - 2}³, the coarser mesh's error)"))
        rec[f"k_ok_uniaxial_{d}"] = bool(all(abs(v) <= k_tol_curve_GPa for v in dkf.values()))
        save(f"uniaxial_{d}_k_check_fine")

    for d in todo if fine is not None else ():
        check_part(lambda d=d: fine_check(d))
