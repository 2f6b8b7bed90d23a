"""PySCF periodic-DFT targets of diamond silicon: a*, B, Ec, C′, C11, C12, C44⁰, C44 (source `pyscf`).

A *setting* is (xc, basis, GTH pseudopotential, k-mesh, FFT mesh, SCF tolerance). This module is the
SCF side: the settings checked with PySCF, the runner (KRKS energies of a cell, `pyscf.pbc`, FFTDF,
Γ-centred Monkhorst–Pack k-mesh; `pyscf_cell` builds the PySCF cell, for the polytypes too) and its
cache. The fits and the strain workflow the energies feed are msdem.targets.eos, the cells
msdem.targets.cells.

- Ec = E_bulk(a*)/atom − E_atom, the isolated spin-polarized atom (triplet ³P, `pyscf.dft.UKS` of
  the molecular code) with the same pseudopotential, basis and functional. (Checked once by hand:
  with gth-dzvp it lies 1.1e-4 Ha = 3 meV below a periodic UKS atom in a 10 Å box at Γ.)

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

from msdem.crystal import PRIM_CELL
from msdem.errors import InputError
from msdem.io_utils import atomic_write_json
from msdem.targets.cells import geometry_key
from msdem.targets.eos import elastic_workflow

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


# --------------------------------------------------------------------------- PySCF and the cache


class SCFCache:
    """Energies of one setting, keyed by a geometry hash, in one JSON file rewritten atomically. Several
    processes may share one file (a record's points split between two cores): a miss looks at the file
    again, and a write merges the file's entries under a lock, so no process drops another's points."""

    def __init__(self, path, header: dict):
        self.path = Path(path)
        self.header = header
        self.entries: dict = self._read(warn=True)

    def _read(self, warn: bool = False) -> dict:
        if not self.path.exists():
            return {}
        try:
            data = json.loads(self.path.read_text())
        except json.JSONDecodeError:
            if warn:
                log.warning("%s: unreadable cache, starting afresh", self.path)
            return {}
        if isinstance(data, dict) and data.get("header") == self.header:
            return data.get("entries", {})
        if data and warn:
            log.warning("%s: cache of another setting or version, starting afresh", self.path)
        return {}

    def get(self, key):
        if key not in self.entries:  # another process may have computed it since
            self.entries.update(self._read())
        return self.entries.get(key)

    def put(self, key, record: dict) -> None:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path.with_name(self.path.name + ".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            self.entries = {**self._read(), **self.entries, key: record}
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


def pyscf_cell(cell_A, positions_A, setting: dict, **extra):
    """The built `pyscf.pbc.gto.Cell` of Si atoms at the positions (Å) in the cell (rows, Å), with the
    setting's basis and pseudopotential; `extra` sets further attributes before the build (mesh,
    ke_cutoff, space_group_symmetry, ...)."""
    from pyscf.pbc import gto

    cell = gto.Cell()
    cell.a = np.asarray(cell_A, float)
    cell.atom = [[ELEMENT, tuple(p)] for p in np.asarray(positions_A, float)]
    cell.unit = "A"
    cell.basis = setting["basis"]
    cell.pseudo = setting["pseudo"]
    for key, value in extra.items():
        setattr(cell, key, value)
    cell.verbose = 0
    cell.build()
    return cell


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
        from pyscf.pbc import dft

        s = self.setting
        cell = pyscf_cell(cell_A, positions_A, s, mesh=self.mesh)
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
