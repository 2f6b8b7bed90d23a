"""PySCF periodic-DFT targets of diamond silicon: a*, B, Ec, C′, C11, C12, C44⁰, C44 (source `pyscf`).

A *setting* is (xc, basis, GTH pseudopotential, k-mesh, FFT mesh, SCF tolerance); for each setting:

- E–V curve: KRKS energies (`pyscf.pbc`, FFTDF, Γ-centred Monkhorst–Pack k-mesh) of the 2-atom
  primitive cell at `n_volumes` volumes Ω_ref·(1 ± max_volume_strain), fitted with ase.eos
  Birch–Murnaghan: a* = (8 Ω0)^(1/3), B = B0 (= Ω d²E/dΩ²). Recentred once if Ω0 falls outside.
- Ec = E_bulk(a*)/atom − E_atom, the isolated spin-polarized atom (triplet ³P, `pyscf.dft.UKS` of
  the molecular code) with the same pseudopotential, basis and functional. (Checked once by hand:
  with gth-dzvp it lies 1.1e-4 Ha = 3 meV below a periodic UKS atom in a 10 Å box at Γ.)
- At a*, strain–energy curves with the deformations of msdem.properties (F acts on the cell and the
  sites; u shifts the second sublattice before F is applied):
      C′   = E_δδ / (4 Ω)   F = diag(1 + δ, 1/(1 + δ), 1)        (volume conserving)
      C44⁰ = E_γγ / Ω       F = I + γ e_x⊗e_y                      (no internal relaxation)
      C44  = E''(γ) / Ω     of E(γ) = min_u E(γ, u e_z)            (internal relaxation)
  A shear in the xy-plane couples, by the Td site symmetry, only to a sublattice shift along z
  (the Kleinman displacement), so the minimum is over u_z: a parabola through u = 0, ±a*|γ|/4
  at each γ. Second derivatives come from polynomial fits (degree 4 for ≥ 5 strains, else 2)
  over 2·n_strains + 1 strains in [−max_strain, max_strain]; with `symmetry` (default) the
  negative strains are the mirror / two-fold-axis images of the positive ones and cost no SCF.
- C11 = B + 4C′/3, C12 = B − 2C′/3.

Energies are eV per atom, lengths Å, moduli GPa (PySCF's Hartree converted with pyscf.data.nist).
Every SCF is logged and cached (one JSON file per setting, keyed by a hash of the geometry), so a
rerun recomputes nothing. A second setting (`convergence`: other basis/k-mesh) is run the same way
and reported beside the primary one in metadata.convergence.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
import warnings
from pathlib import Path

import numpy as np

from msdem.crystal import PRIM_CELL, PRIM_SITES, ortho_strain, shear_strain
from msdem.errors import InputError
from msdem.io_utils import atomic_write_json
from msdem.units import EV_PER_A3_TO_GPA

log = logging.getLogger(__name__)

ELEMENT = "Si"
ATOM_SPIN = 2  # 2S of the isolated Si atom (3s² 3p², ³P)
CACHE_FORMAT = 1

SCF_KEYS = ("xc", "basis", "pseudo", "kmesh", "mesh", "conv_tol")
CONVERGENCE_KEYS = ("basis", "kmesh", "ecut", "mesh")


# --------------------------------------------------------------------------- settings


def _filled(raw: dict | None, where: str) -> dict:
    """The targets.pyscf block validated against the config schema, its defaults filled in."""
    from msdem.config import block_settings

    try:
        return block_settings(raw, "targets.pyscf")
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _default_pseudo(xc: str, where: str) -> str:
    from pyscf.dft import libxc

    family = libxc.xc_type(xc)
    if family == "LDA":
        return "gth-pade"
    if family == "GGA" and xc.strip().lower() in ("pbe", "pbe,pbe", "gga_x_pbe,gga_c_pbe"):
        return "gth-pbe"
    raise InputError(f"{where}: targets.pyscf.pseudo: no default GTH pseudopotential for xc '{xc}' "
                     "(give one, e.g. gth-pade for LDA, gth-pbe for PBE)")


def check_semantics(setting: dict, where: str, prefix: str = "targets.pyscf") -> None:
    """Names PySCF must know: the functional (libxc), the GTH basis and pseudopotential for Si.
    Fills in the default pseudopotential of the functional when `pseudo` is None."""
    from pyscf import gto
    from pyscf.dft import libxc

    xc = setting["xc"]
    if xc.strip().lower() in ("lda", "lda,"):
        raise InputError(f"{where}: {prefix}.xc: '{xc}' is Slater exchange only in PySCF; "
                         "write 'lda,vwn' (or 'lda,pw') for LDA exchange-correlation")
    try:
        libxc.parse_xc(xc)
        family = libxc.xc_type(xc)
    except (KeyError, ValueError, TypeError) as exc:
        raise InputError(f"{where}: {prefix}.xc: '{xc}' is not a functional PySCF/libxc knows ({exc})") from None
    if family not in ("LDA", "GGA") or libxc.is_hybrid_xc(xc):
        raise InputError(f"{where}: {prefix}.xc: '{xc}' is {family}{' hybrid' if libxc.is_hybrid_xc(xc) else ''}; "
                         "expected a local or semi-local (LDA/GGA) functional")
    if setting["pseudo"] is None:
        setting["pseudo"] = _default_pseudo(xc, where)
    for key, loader, what in (("basis", gto.basis.load, "basis set"), ("pseudo", gto.basis.load_pseudo, "pseudopotential")):
        name = setting[key]
        if not str(name).lower().startswith("gth-"):
            raise InputError(f"{where}: {prefix}.{key}: '{name}' is not a GTH {what} "
                             "(expected a gth-* name, e.g. gth-szv, gth-dzvp, gth-pade)")
        try:
            data = loader(name, ELEMENT)
        except Exception:  # pyscf raises BasisNotFoundError, KeyError or RuntimeError by version
            data = None
        if not data:
            raise InputError(f"{where}: {prefix}.{key}: '{name}' is not a {what} PySCF knows for {ELEMENT}")


def resolve_settings(raw: dict | None, where: str = "config") -> tuple[dict, dict | None]:
    """(primary setting, convergence setting or None): defaults filled in, names checked with PySCF."""
    try:
        import pyscf  # noqa: F401
    except ImportError:
        raise InputError(f"{where}: targets.source: 'pyscf' needs PySCF (pip install -e .[dft])") from None
    raw = _filled(raw, where)  # a given mesh makes ecut's default null (the schema's if/then)
    if raw["ecut"] is not None and raw["mesh"] is not None:
        raise InputError(f"{where}: targets.pyscf: give ecut or mesh, not both")
    primary = {k: v for k, v in raw.items() if k != "convergence"}
    primary["kmesh"] = [int(k) for k in primary["kmesh"]]
    if primary["mesh"] is not None:
        primary["mesh"] = [int(m) for m in primary["mesh"]]
    check_semantics(primary, where)
    conv = raw["convergence"]
    if not conv:
        return primary, None
    if "ecut" in conv and "mesh" in conv:
        raise InputError(f"{where}: targets.pyscf.convergence: give ecut or mesh, not both")
    second = {**primary, **conv}
    if "mesh" in conv:
        second["ecut"] = None
    elif "ecut" in conv:
        second["mesh"] = None
    second["kmesh"] = [int(k) for k in second["kmesh"]]
    check_semantics(second, where, "targets.pyscf.convergence")
    if all(second[k] == primary[k] for k in CONVERGENCE_KEYS):
        raise InputError(f"{where}: targets.pyscf.convergence: the same setting as the primary one "
                         "(change basis, kmesh or the grid)")
    return primary, second


# --------------------------------------------------------------------------- geometry


def diamond_geometry(a_A: float, f=None, u_z_A: float = 0.0):
    """(cell rows, positions) in Å of the 2-atom cell at lattice constant a, deformed by F, the
    second sublattice shifted by u_z e_z before F acts (msdem.properties's convention)."""
    f = np.eye(3) if f is None else np.asarray(f, float)
    sites = a_A * PRIM_SITES
    sites[1, 2] += u_z_A
    return (a_A * PRIM_CELL) @ f.T, sites @ f.T


def geometry_key(cell_A, positions_A) -> str:
    text = json.dumps([np.round(np.asarray(cell_A, float), 10).tolist(),
                       np.round(np.asarray(positions_A, float), 10).tolist()])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


# --------------------------------------------------------------------------- fits


def fit_eos(volumes_A3, energies_eV) -> dict:
    """Birch–Murnaghan fit (ase.eos) of E per atom (eV) against the volume per atom (Å³)."""
    from ase.eos import EquationOfState

    eos = EquationOfState(np.asarray(volumes_A3, float), np.asarray(energies_eV, float), eos="birchmurnaghan")
    v0, e0, b = eos.fit(warn=False)
    return {"V0_A3": float(v0), "E0_eV": float(e0), "B_eV_A3": float(b), "B_GPa": float(b) * EV_PER_A3_TO_GPA,
            "B_prime": float(eos.eos_parameters[2]), "a0_A": float((8.0 * v0) ** (1.0 / 3.0))}


def curvature(strains, energies_eV) -> float:
    """d²E/dx² at x = 0 from a polynomial fit (degree 4 with ≥ 5 points, else 2)."""
    x = np.asarray(strains, float)
    e = np.asarray(energies_eV, float)
    deg = 4 if len(x) >= 5 else 2
    if len(x) < deg + 1:
        raise ValueError(f"need at least {deg + 1} strains for a degree-{deg} fit, got {len(x)}")
    scale = float(np.max(np.abs(x)))
    c = np.polynomial.polynomial.polyfit(x / scale, e - e.mean(), deg)
    return float(2.0 * c[2] / scale**2)


def parabola_minimum(u, energies_eV) -> tuple[float, float]:
    """(u*, E*) of the parabola through (u, E)."""
    u = np.asarray(u, float)
    c = np.polynomial.polynomial.polyfit(u, np.asarray(energies_eV, float), 2)
    if not c[2] > 0:
        raise RuntimeError(f"energy is not convex in the sublattice shift (E = {c[0]:.6f} + {c[1]:.4g} u + {c[2]:.4g} u²)")
    return float(-c[1] / (2 * c[2])), float(c[0] - c[1] ** 2 / (4 * c[2]))


def strain_grid(n_strains: int, max_strain: float) -> np.ndarray:
    return max_strain * np.arange(-n_strains, n_strains + 1) / n_strains


# --------------------------------------------------------------------------- the workflow


def elastic_workflow(energy_fn, *, a_guess, n_volumes, max_volume_strain, n_strains, max_strain, symmetry,
                     **_ignored) -> dict:
    """a0, B, C′, C11, C12, C44⁰, C44 of any `energy_fn(cell_A, positions_A, label) -> eV/atom`
    (a PySCF setting, or the Tersoff kernel in the tests), with the curves and wall times."""
    gpa = EV_PER_A3_TO_GPA
    wall = {}

    t0 = time.perf_counter()
    omega_ref = a_guess**3 / 8.0
    for attempt in range(2):
        vols = omega_ref * (1.0 + np.linspace(-max_volume_strain, max_volume_strain, n_volumes))
        energies = []
        for v in vols:
            a = (8.0 * v) ** (1.0 / 3.0)
            energies.append(energy_fn(*diamond_geometry(a), f"e_v a={a:.5f}"))
        eos = fit_eos(vols, energies)
        if vols[1] <= eos["V0_A3"] <= vols[-2]:
            break
        if attempt == 1 or not (0.5 * vols[0] < eos["V0_A3"] < 2.0 * vols[-1]):
            raise RuntimeError(f"E–V minimum Ω0 = {eos['V0_A3']:.3f} Å³ outside the scanned "
                               f"{vols[0]:.3f}–{vols[-1]:.3f} Å³ (set targets.pyscf.a_guess nearer)")
        log.warning("E–V minimum a = %.4f Å near the edge of the scan around %.4f Å: rescanning around it",
                    eos["a0_A"], (8.0 * omega_ref) ** (1.0 / 3.0))
        omega_ref = eos["V0_A3"]
    wall["e_v"] = time.perf_counter() - t0

    a = eos["a0_A"]
    omega = a**3 / 8.0
    t0 = time.perf_counter()
    e0 = energy_fn(*diamond_geometry(a), "ref a*")
    wall["reference"] = time.perf_counter() - t0
    x = strain_grid(n_strains, max_strain)
    # Symmetry: the x↔y mirror maps F(δ) to F(1/(1 + δ) − 1), the two-fold axis along x maps (γ, u_z)
    # to (−γ, −u_z); both keep the crystal and the Γ-centred k-mesh. With `symmetry`, the negative
    # strains are these images of the positive ones (x_cp = 1/(1 + |δ|) − 1 < 0) and cost no SCF.
    x_cp = np.where(x < 0, 1.0 / (1.0 + np.abs(x)) - 1.0, x) if symmetry else x

    def ortho_energy(i):
        if x[i] == 0:
            return e0
        d = abs(x[i]) if symmetry else x_cp[i]
        return energy_fn(*diamond_geometry(a, ortho_strain(d)), f"c_prime delta={d:+.4f}")

    def shear_energy(g, u_z=0.0):
        if g == 0 and u_z == 0:
            return e0
        if symmetry and g < 0:
            g, u_z = -g, -u_z
        label = f"c44_0 gamma={g:+.4f}" if u_z == 0 else f"c44 gamma={g:+.4f} u_z={u_z:+.5f}"
        return energy_fn(*diamond_geometry(a, shear_strain(g), u_z), label)

    t0 = time.perf_counter()
    e_ortho = [ortho_energy(i) for i in range(len(x))]
    wall["c_prime"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    e_shear = [shear_energy(g) for g in x]
    wall["c44_0"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    e_relaxed, u_star = [], []
    for g, e_unrelaxed in zip(x, e_shear):
        if g == 0:  # the unstrained crystal: u_z = 0 by symmetry
            e_relaxed.append(e0)
            u_star.append(0.0)
            continue
        s = 0.25 * a * abs(g)
        u = np.array([-s, 0.0, s])
        e_u = [shear_energy(g, u_z) if u_z != 0 else e_unrelaxed for u_z in u]
        us, es = parabola_minimum(u, e_u)
        if abs(us) > s:
            log.warning("relaxed shift u_z = %.5f Å at γ = %+.4f lies outside the sampled ±%.5f Å", us, g, s)
        e_relaxed.append(es)
        u_star.append(us)
    wall["c44"] = time.perf_counter() - t0

    bulk = eos["B_GPa"]
    cp = curvature(x_cp, e_ortho) / (4.0 * omega) * gpa
    c44_0 = curvature(x, e_shear) / omega * gpa
    c44 = curvature(x, e_relaxed) / omega * gpa
    nz = x != 0
    values = {"a0": a, "B": bulk, "C_prime": cp, "C11": bulk + 4.0 * cp / 3.0, "C12": bulk - 2.0 * cp / 3.0,
              "C44_0": c44_0, "C44": c44}
    return {
        "values": values,
        "E_bulk_eV": float(e0),
        "eos": {**eos, "volumes_A3": vols.tolist(), "energies_eV": [float(e) for e in energies]},
        "curves": {
            "symmetry": bool(symmetry),
            "c_prime_delta": x_cp.tolist(),
            "c_prime_energies_eV": [float(e) for e in e_ortho],
            "c44_gamma": x.tolist(),
            "c44_0_energies_eV": [float(e) for e in e_shear],
            "c44_relaxed_energies_eV": [float(e) for e in e_relaxed],
            "c44_relaxed_u_z_A": u_star,
            "du_z_dgamma_A": float(np.polyfit(x[nz], np.asarray(u_star)[nz], 1)[0]),
        },
        "wall_time_s": wall,
    }


# --------------------------------------------------------------------------- PySCF and the cache


class SCFCache:
    """Energies of one setting, keyed by a geometry hash, in one JSON file rewritten atomically."""

    def __init__(self, path, header: dict):
        self.path = Path(path)
        self.header = header
        self.entries: dict = {}
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text())
            except json.JSONDecodeError:
                log.warning("%s: unreadable cache, starting afresh", self.path)
                data = {}
            if data.get("header") == header:
                self.entries = data.get("entries", {})
            elif data:
                log.warning("%s: cache of another setting or version, starting afresh", self.path)

    def get(self, key):
        return self.entries.get(key)

    def put(self, key, record: dict) -> None:
        self.entries[key] = record
        atomic_write_json(self.path, {"header": self.header, "entries": self.entries})


def fft_mesh(setting: dict) -> list[int]:
    """The FFT mesh of every geometry of a setting: `mesh`, or the one `ecut` gives at a_guess."""
    if setting.get("mesh"):
        return [int(m) for m in setting["mesh"]]
    from pyscf.data.nist import BOHR
    from pyscf.pbc import tools

    cell_bohr = setting["a_guess"] * PRIM_CELL / BOHR
    return [int(m) for m in tools.cutoff_to_mesh(cell_bohr, float(setting["ecut"]))]


def setting_label(setting: dict) -> str:
    k = "x".join(str(n) for n in setting["kmesh"])
    return f"{setting['xc'].replace(',', '-')}_{setting['basis']}_{setting['pseudo']}_k{k}"


class PySCFRunner:
    """energy_fn of a setting: bulk KRKS energies per atom (eV), cached, each SCF logged."""

    def __init__(self, setting: dict, cache_dir):
        import pyscf

        self.setting = setting
        self.mesh = fft_mesh(setting)
        scf = {k: setting[k] for k in SCF_KEYS}
        scf["mesh"] = self.mesh
        self.header = {"format": CACHE_FORMAT, "pyscf": pyscf.__version__, "element": ELEMENT, **scf}
        digest = hashlib.sha256(json.dumps(self.header, sort_keys=True).encode()).hexdigest()[:12]
        self.cache = SCFCache(Path(cache_dir) / f"{setting_label(setting)}_{digest}.json", self.header)
        self.calls: list[dict] = []  # one per energy request: label, wall_s, cached
        self._dm = None

    def _log(self, label, rec, cached):
        log.info("SCF %s %s: E = %.10f Ha = %.6f eV/atom, converged %s in %s cycles, %.1f s%s",
                 setting_label(self.setting), label, rec["energy_Ha"], rec["energy_eV_per_atom"], rec["converged"],
                 rec["cycles"], rec["wall_s"], " (cached)" if cached else "")

    def __call__(self, cell_A, positions_A, label: str) -> float:
        key = geometry_key(cell_A, positions_A)
        rec = self.cache.get(key)
        if rec is not None:
            self._log(label, rec, True)
            self.calls.append({"label": label, "wall_s": rec["wall_s"], "cached": True})
            return rec["energy_eV_per_atom"]
        from pyscf.data.nist import HARTREE2EV
        from pyscf.pbc import dft, gto

        s = self.setting
        cell = gto.Cell()
        cell.a = np.asarray(cell_A, float)
        cell.atom = [[ELEMENT, tuple(p)] for p in np.asarray(positions_A, float)]
        cell.unit = "A"
        cell.basis = s["basis"]
        cell.pseudo = s["pseudo"]
        cell.mesh = self.mesh
        cell.verbose = 0
        cell.build()
        kpts = cell.make_kpts(s["kmesh"])
        mf = dft.KRKS(cell, kpts)
        mf.xc = s["xc"]
        mf.conv_tol = s["conv_tol"]
        t0 = time.perf_counter()
        dm0 = self._dm if self._dm is not None and np.shape(self._dm) == (len(kpts), cell.nao, cell.nao) else None
        energy = mf.kernel(dm0)
        if not mf.converged:
            log.warning("SCF %s did not converge in %d cycles; retrying with second-order SCF", label, mf.max_cycle)
            dm = mf.make_rdm1()
            mf = mf.newton()
            energy = mf.kernel(dm)
        wall = time.perf_counter() - t0
        if not mf.converged:
            raise RuntimeError(f"PySCF SCF did not converge: {setting_label(s)} {label}")
        self._dm = mf.make_rdm1()
        n_atoms = len(cell.atom)
        rec = {"label": label, "energy_Ha": float(energy), "energy_eV_per_atom": float(energy) * HARTREE2EV / n_atoms,
               "converged": bool(mf.converged), "cycles": int(getattr(mf, "cycles", -1)), "wall_s": wall,
               "cell_A": np.asarray(cell_A, float).tolist(), "positions_A": np.asarray(positions_A, float).tolist()}
        self.cache.put(key, rec)
        self._log(label, rec, False)
        self.calls.append({"label": label, "wall_s": wall, "cached": False})
        return rec["energy_eV_per_atom"]

    def atom_energy(self) -> float:
        """E of the isolated spin-polarized atom (molecular UKS, same pseudopotential, basis, xc), eV."""
        key = f"atom/{ELEMENT}/UKS/2S={ATOM_SPIN}"
        rec = self.cache.get(key)
        if rec is None:
            from pyscf import dft, gto
            from pyscf.data.nist import HARTREE2EV

            s = self.setting
            mol = gto.M(atom=f"{ELEMENT} 0 0 0", basis=s["basis"], pseudo=s["pseudo"], spin=ATOM_SPIN, verbose=0)
            mf = dft.UKS(mol)
            mf.xc = s["xc"]
            mf.conv_tol = s["conv_tol"]
            mf.grids.level = 5
            t0 = time.perf_counter()
            with warnings.catch_warnings():  # pyscf: "Function int1e_r2_origi_sph not found" (harmless)
                warnings.filterwarnings("ignore", message="Function int1e_", category=UserWarning)
                energy = mf.kernel()
                s2 = float(mf.spin_square()[0])
            wall = time.perf_counter() - t0
            if not mf.converged:
                raise RuntimeError(f"PySCF SCF of the isolated atom did not converge: {setting_label(s)}")
            rec = {"label": "atom", "energy_Ha": float(energy), "energy_eV_per_atom": float(energy) * HARTREE2EV,
                   "converged": True, "cycles": int(getattr(mf, "cycles", -1)), "wall_s": wall, "spin_square": s2}
            self.cache.put(key, rec)
            self._log("atom (UKS)", rec, False)
            self.calls.append({"label": "atom", "wall_s": wall, "cached": False})
        else:
            self._log("atom (UKS)", rec, True)
            self.calls.append({"label": "atom", "wall_s": rec["wall_s"], "cached": True})
        return rec["energy_eV_per_atom"]


def run_setting(setting: dict, cache_dir) -> dict:
    """All eight properties of one setting, with the curves, timings and SCF counts."""
    t_start = time.perf_counter()
    runner = PySCFRunner(setting, cache_dir)
    t0 = time.perf_counter()
    e_atom = runner.atom_energy()
    t_atom = time.perf_counter() - t0
    res = elastic_workflow(runner, **setting)
    values = {"a0": res["values"]["a0"], "Ec": res["E_bulk_eV"] - e_atom,
              **{k: v for k, v in res["values"].items() if k != "a0"}}
    scf_s: dict = {}
    for call in runner.calls:
        part = call["label"].split()[0]
        scf_s[part] = scf_s.get(part, 0.0) + call["wall_s"]
    wall = {"atom": t_atom, **res["wall_time_s"], "total": time.perf_counter() - t_start}
    return {
        "setting": {**setting, "mesh": runner.mesh, "ecut_Ha": setting.get("ecut")},
        "values": values,
        "E_bulk_eV_per_atom": res["E_bulk_eV"],
        "E_atom_eV": e_atom,
        "eos": res["eos"],
        "curves": res["curves"],
        "wall_time_s": wall,
        "scf_time_s": scf_s,  # summed SCF times, cached ones included: the compute cost of each part
        "n_scf": len(runner.calls),
        "n_scf_computed": sum(not c["cached"] for c in runner.calls),
        "cache_file": str(runner.cache.path),
    }


def _describe(setting: dict) -> dict:
    s = setting
    return {"functional": s["xc"], "basis": s["basis"], "pseudopotential": s["pseudo"], "kmesh": s["kmesh"],
            "kpoints": "Γ-centred Monkhorst–Pack (cell.make_kpts)", "fft_mesh": s["mesh"], "ecut_Ha": s.get("ecut_Ha"),
            "conv_tol_Ha": s["conv_tol"], "n_volumes": s["n_volumes"], "max_volume_strain": s["max_volume_strain"],
            "n_strains": s["n_strains"], "max_strain": s["max_strain"], "symmetry": s["symmetry"],
            "a_guess_A": s["a_guess"]}


def pyscf_targets(settings: dict | None, cache_dir, where: str = "config", threads: int | None = None) -> dict:
    """targets.json content (source `pyscf`) from the `targets.pyscf` block of the config."""
    from msdem.config import validate
    from msdem.targets import TARGET_KEYS, UNITS

    primary, second = resolve_settings(settings, where)
    import pyscf
    from pyscf import lib

    if threads:
        lib.num_threads(int(threads))
    t0 = time.perf_counter()
    main = run_setting(primary, cache_dir)
    runs = [main] + ([run_setting(second, cache_dir)] if second else [])
    total = time.perf_counter() - t0

    def summary(run):
        return {**_describe(run["setting"]), "values": run["values"], "wall_time_s": run["wall_time_s"],
                "scf_time_s": run["scf_time_s"], "n_scf": run["n_scf"], "n_scf_computed": run["n_scf_computed"]}

    meta = {
        "code": f"PySCF {pyscf.__version__}",
        "method": ("pyscf.pbc.dft.KRKS (FFTDF) of the 2-atom primitive cell; isolated atom: pyscf.dft.UKS, "
                   f"2S = {ATOM_SPIN}, same basis, pseudopotential and functional"),
        **_describe(main["setting"]),
        "E_bulk_eV_per_atom": main["E_bulk_eV_per_atom"],
        "E_atom_eV": main["E_atom_eV"],
        "eos": main["eos"],
        "curves": main["curves"],
        "wall_time_s": main["wall_time_s"],
        "scf_time_s": main["scf_time_s"],
        "n_scf": main["n_scf"],
        "n_scf_computed": main["n_scf_computed"],
        "cache_file": main["cache_file"],
        "total_wall_time_s": total,
        "threads": lib.num_threads(),
    }
    if second:
        meta["convergence"] = {
            "primary": summary(main),
            "check": summary(runs[1]),
            "difference": {k: runs[1]["values"][k] - main["values"][k] for k in TARGET_KEYS},
        }
    out = {
        "source": "pyscf",
        "reference": (f"PySCF {pyscf.__version__} periodic DFT, {primary['xc']}, {primary['basis']}, {primary['pseudo']}, "
                      f"k-mesh {'x'.join(map(str, primary['kmesh']))} (msdem.targets.pyscf_dft)"),
        "values": {k: float(main["values"][k]) for k in TARGET_KEYS},
        "units": UNITS,
        "metadata": meta,
    }
    validate(out, "targets.schema.json", where)
    return out
