"""PySCF-DFT targets: the fits and deformations (fast, no DFT), settings errors, the SCF cache, and
one small LDA run against experiment (slow).

References: the third-order Birch–Murnaghan E(V) written out here (Birch, PRB 71, 809 (1947)); the
exact Hessian properties of msdem.properties for the Tersoff path (same deformations); for the slow
test, the experimental a = 5.431 Å and B = 99 GPa of the paper's Table 1 (config/dft_ci.yaml gave
a* = 5.466 Å, B = 90.9 GPa: +0.6 %, −8 %).
"""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from msdem.errors import InputError
from msdem.targets import TARGET_KEYS, read_targets, write_targets
from msdem.crystal import PRIM_CELL, ortho_strain, shear_strain
from msdem.targets import cells, eos
from msdem.targets import pyscf_dft as dft
from msdem.units import EV_PER_A3_TO_GPA


def birch_murnaghan(v, e0, b0, bp, v0):
    """Third-order Birch–Murnaghan energy, written independently of ase.eos."""
    x = (v0 / v) ** (2.0 / 3.0) - 1.0
    return e0 + 9.0 * v0 * b0 / 16.0 * (x**3 * bp + x**2 * (6.0 - 4.0 * (v0 / v) ** (2.0 / 3.0)))


def test_eos_fit_recovers_synthetic_birch_murnaghan():
    e0, b0, bp, v0 = -5.42, 99.0 / EV_PER_A3_TO_GPA, 4.2, 20.02
    vols = v0 * (1.0 + np.linspace(-0.06, 0.06, 7)) * 1.01  # minimum off the centre of the scan
    fit = eos.fit_eos(vols, birch_murnaghan(vols, e0, b0, bp, v0))
    # exact data: round-off only (observed 5e-15, 7e-16, 0, 5e-15, 2e-16 relative)
    assert fit["B_GPa"] == pytest.approx(99.0, rel=5e-13)
    assert fit["V0_A3"] == pytest.approx(v0, rel=5e-14)
    assert fit["E0_eV"] == pytest.approx(e0, abs=1e-13)
    assert fit["B_prime"] == pytest.approx(bp, rel=5e-13)
    assert fit["a0_A"] == pytest.approx((8 * v0) ** (1 / 3), rel=1e-14)


def test_curvature_and_parabola_are_exact_for_polynomials():
    x = eos.strain_grid(2, 0.02)
    assert x.tolist() == pytest.approx([-0.02, -0.01, 0.0, 0.01, 0.02])
    e = -5.0 + 0.5 * 13.0 * x**2 + 7.0 * x**3 - 40.0 * x**4
    assert eos.curvature(x, e) == pytest.approx(13.0, rel=5e-12)  # round-off / h²: 6e-14 observed
    x3 = eos.strain_grid(1, 0.01)
    assert eos.curvature(x3, 2.0 + 0.5 * 9.0 * x3**2) == pytest.approx(9.0, rel=2e-11)  # 3.6e-13 observed
    u = np.array([-0.01, 0.0, 0.01])
    us, es = eos.parabola_minimum(u, 1.0 + 3.0 * (u - 0.004) ** 2)
    assert us == pytest.approx(0.004) and es == pytest.approx(1.0)
    with pytest.raises(RuntimeError, match="not convex"):
        eos.parabola_minimum(u, -(u**2))


def test_deformations_are_those_of_msdem_properties():
    from msdem.properties import deformation

    a = 5.43
    for d, g in [(0.013, 0.0), (0.0, -0.017)]:
        f = ortho_strain(d) if d else shear_strain(g)
        assert np.allclose(f, np.asarray(deformation(0.0, d, g)))
        cell, pos = cells.diamond_geometry(a, f, u_z_A=0.02)
        assert np.allclose(cell, a * PRIM_CELL @ f.T)
        assert np.allclose(pos[1], (a * np.array([0.25, 0.25, 0.25]) + [0, 0, 0.02]) @ f.T)
        assert abs(np.linalg.det(cell)) == pytest.approx(a**3 / 4, rel=1e-13)  # both strains conserve the volume
    assert cells.geometry_key(cell, pos) == cells.geometry_key(cell + 1e-13, pos)
    assert cells.geometry_key(cell, pos) != cells.geometry_key(cell, pos + [0, 0, 1e-6])


@pytest.fixture(scope="module")
def tersoff_energy():
    from msdem.tersoff import PAPER_TABLE2
    from msdem.tersoff.kernel import TersoffNumba

    engine = TersoffNumba(PAPER_TABLE2)
    return lambda cell, pos, label: engine.compute(pos, cell)[0] / len(pos)


@pytest.mark.parametrize("symmetry", [True, False])
def test_workflow_reproduces_exact_tersoff_properties(tersoff_energy, symmetry):
    """The DFT path's fits and strains, run on the Tersoff kernel, against the exact Hessian path:
    this checks the deformations, the polynomial fits, the symmetry images of the negative strains
    and that the sublattice shift along z recovers the full internal relaxation (msdem.properties
    minimizes over all 3 components)."""
    from msdem.properties import diamond_properties
    from msdem.tersoff import PAPER_TABLE2

    calls = []
    res = eos.elastic_workflow(lambda c, p, label: calls.append(label) or tersoff_energy(c, p, label),
                               a_guess=5.40, n_volumes=7, max_volume_strain=0.06, n_strains=2, max_strain=0.02,
                               symmetry=symmetry)
    distinct = {label for label in calls if not label.startswith("e_v")}
    assert len(distinct) == 1 + (8 if symmetry else 16)  # a*, then C′, C44⁰, C44 strains
    exact = diamond_properties(PAPER_TABLE2)
    got = res["values"]
    assert got["a0"] == pytest.approx(exact["a0"], rel=1e-5)
    assert got["B"] == pytest.approx(exact["B"], rel=2e-3)  # Birch–Murnaghan over ±6 % in volume
    for k in ("C_prime", "C44_0", "C44"):
        assert got[k] == pytest.approx(exact[k], rel=1e-4), k
    assert got["C44"] < got["C44_0"]
    assert res["curves"]["du_z_dgamma_A"] != 0.0


class FakeRunner:
    """Stands in for PySCFRunner: Tersoff energies, the same bookkeeping."""

    energy = None

    def __init__(self, setting, cache_dir):
        self.setting, self.calls, self.mesh = setting, [], [9, 9, 9]
        self.cache = type("C", (), {"path": f"{cache_dir}/fake.json"})()

    def __call__(self, cell, pos, label):
        self.calls.append({"label": label, "wall_s": 0.0, "cached": False})
        return FakeRunner.energy(cell, pos, label)

    def atom_energy(self):
        self.calls.append({"label": "atom", "wall_s": 0.0, "cached": False})
        return 0.0


def test_cli_writes_valid_targets_with_both_settings(tmp_path, monkeypatch, tersoff_energy):
    pytest.importorskip("pyscf")
    from msdem import cli

    FakeRunner.energy = tersoff_energy
    monkeypatch.setattr(dft, "PySCFRunner", FakeRunner)
    config = yaml.safe_load(open("config/dft.yaml"))
    config["targets"]["pyscf"]["convergence"] = {"basis": "gth-szv", "kmesh": [2, 2, 2]}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "targets.json"
    assert cli.main(["targets", "--config", str(path), "--output", str(out), "--cache", str(tmp_path / "cache")]) == 0
    targets = read_targets(out)
    assert targets["source"] == "pyscf" and set(targets["values"]) == set(TARGET_KEYS)
    meta = targets["metadata"]
    for key in ("functional", "basis", "kmesh", "fft_mesh", "ecut_Ha", "conv_tol_Ha", "wall_time_s", "scf_time_s"):
        assert key in meta, key
    conv = meta["convergence"]
    assert conv["primary"]["basis"] == config["targets"]["pyscf"]["basis"]
    assert conv["check"]["basis"] == "gth-szv" and conv["check"]["kmesh"] == [2, 2, 2]
    assert conv["check"]["functional"] == conv["primary"]["functional"] == "lda,vwn"
    assert set(conv["difference"]) == set(TARGET_KEYS)
    assert targets["values"]["Ec"] < 0


def _config_with(tmp_path, pyscf_block, source="pyscf"):
    config = yaml.safe_load(open("config/config.yaml"))
    config["targets"] = {"source": source, **({"pyscf": pyscf_block} if pyscf_block is not None else {})}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


@pytest.mark.parametrize(
    "block, expect",
    [
        ({"kmesh": [0, 2, 2]}, "targets.pyscf.kmesh.0: 0 is less than the minimum of 1"),
        ({"kmesh": [2, 2]}, "targets.pyscf.kmesh: [2, 2] is too short"),
        ({"basis": "gth-nonsense"}, "targets.pyscf.basis: 'gth-nonsense' is not a basis set PySCF knows for Si"),
        ({"basis": "sto-3g"}, "targets.pyscf.basis: 'sto-3g' is not a GTH basis set"),
        ({"xc": "nonsense"}, "targets.pyscf.xc: 'nonsense' is not a functional PySCF/libxc knows"),
        ({"xc": "lda"}, "targets.pyscf.xc: 'lda' is Slater exchange only in PySCF"),
        ({"pseudo": "gth-nonsense"}, "targets.pyscf.pseudo: 'gth-nonsense' is not a pseudopotential PySCF knows"),
        ({"convergence": {"basis": "gth-nonsense"}}, "targets.pyscf.convergence.basis: 'gth-nonsense' is not a basis"),
        ({"convergence": {"kmesh": [3, 3, 3]}}, "targets.pyscf.convergence: the same setting as the primary one"),
        ({"ecut": 40, "mesh": [20, 20, 20]}, "targets.pyscf: give ecut or mesh, not both"),
        ({"cutoff": 40}, "targets.pyscf: unknown key 'cutoff' (expected one of:"),
        (None, "targets.source: 'dft' is not one of"),
    ],
)
def test_bad_settings_give_one_line_errors_naming_the_key(tmp_path, block, expect):
    pytest.importorskip("pyscf")
    path = _config_with(tmp_path, block, source="dft" if block is None else "pyscf")
    out = subprocess.run([sys.executable, "-m", "msdem.cli", "targets", "--config", str(path),
                          "--output", str(tmp_path / "o.json"), "--cache", str(tmp_path / "cache")],
                         capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    assert expect in out.stderr and "Traceback" not in out.stderr
    errors = [line for line in out.stderr.splitlines() if line.startswith("msdem: error:")]
    assert len(errors) == 1 and str(path) in errors[0]
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "cache").exists()


def test_resolve_settings_defaults_and_convergence():
    pytest.importorskip("pyscf")
    primary, second = dft.resolve_settings({"convergence": {"basis": "gth-tzvp", "kmesh": [4, 4, 4]}}, "c.yaml")
    assert primary["xc"] == "lda,vwn" and primary["pseudo"] == "gth-pade" and primary["kmesh"] == [3, 3, 3]
    assert second["basis"] == "gth-tzvp" and second["kmesh"] == [4, 4, 4] and second["xc"] == primary["xc"]
    assert dft.resolve_settings({"xc": "pbe"})[0]["pseudo"] == "gth-pbe"
    with pytest.raises(InputError, match="targets.pyscf.pseudo: no default"):
        dft.resolve_settings({"xc": "blyp"})
    with pytest.raises(InputError, match="targets.pyscf.xc: 'b3lyp' is GGA hybrid"):
        dft.resolve_settings({"xc": "b3lyp", "pseudo": "gth-pbe"})


@pytest.mark.parametrize("name", ["config/dft.yaml", "config/dft_ci.yaml"])
def test_dft_configs_validate_and_have_two_settings(name):
    pytest.importorskip("pyscf")
    from msdem.config import load_config

    config = load_config(name)
    assert config["targets"]["source"] == "pyscf"
    primary, second = dft.resolve_settings(config["targets"]["pyscf"], name)
    assert second is not None and (second["basis"], second["kmesh"]) != (primary["basis"], primary["kmesh"])
    if name == "config/dft.yaml":  # written out in full: the same as the code's defaults
        assert primary == dft.resolve_settings({}, name)[0]


def test_scf_cache_is_keyed_by_setting_and_geometry(tmp_path, caplog):
    """A real (tiny) PySCF SCF: computed once, then read back by a fresh runner."""
    pytest.importorskip("pyscf")
    setting, _ = dft.resolve_settings({"basis": "gth-szv", "kmesh": [1, 1, 1], "mesh": [9, 9, 9], "conv_tol": 1e-7})
    cell, pos = cells.diamond_geometry(5.43)
    first = dft.PySCFRunner(setting, tmp_path)
    with caplog.at_level("INFO", logger="msdem.targets.pyscf_dft"):
        e1 = first(cell, pos, "e_v test")
    assert "converged True" in caplog.text and "(cached)" not in caplog.text
    again = dft.PySCFRunner(setting, tmp_path)
    assert again(cell, pos, "e_v test") == e1 and again.calls[0]["cached"]
    assert np.isfinite(e1) and e1 < 0
    stored = json.loads(first.cache.path.read_text())
    assert stored["header"]["basis"] == "gth-szv" and len(stored["entries"]) == 1
    other = dft.PySCFRunner({**setting, "kmesh": [2, 1, 1]}, tmp_path)
    assert other.cache.path != first.cache.path and other.cache.get(cells.geometry_key(cell, pos)) is None


@pytest.mark.slow
def test_lda_small_setting_meets_experiment(tmp_path, request):
    """config/dft_ci.yaml end to end: LDA a* within 2 % of 5.431 Å, B within 15 % of 99 GPa,
    C44 < C44⁰; then a rerun computes no SCF (all cached). Minutes: runs only with `-m slow`."""
    if "slow" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("DFT run of several minutes: select it with -m slow")
    pytest.importorskip("pyscf")
    from msdem import cli

    out, cache = tmp_path / "targets.json", tmp_path / "cache"
    args = ["targets", "--config", "config/dft_ci.yaml", "--output", str(out), "--cache", str(cache)]
    assert cli.main(args) == 0
    targets = read_targets(out)
    v = targets["values"]
    print(json.dumps({"values": v, "convergence": targets["metadata"].get("convergence", {}).get("check", {}).get("values"),
                      "wall_time_s": targets["metadata"]["total_wall_time_s"]}, indent=1))
    assert v["a0"] == pytest.approx(5.431, rel=0.02)
    assert v["B"] == pytest.approx(99.0, rel=0.15)
    assert v["C44"] < v["C44_0"]
    assert -6.5 < v["Ec"] < -3.5
    assert cli.main(args) == 0
    again = read_targets(out)
    assert again["metadata"]["n_scf_computed"] == 0 and again["values"] == v
    write_targets(again, tmp_path / "copy.json")


def test_two_processes_share_one_scf_cache_without_dropping_points(tmp_path):
    """Two caches of one file (two processes splitting a record's SCFs): each sees the other's point on a miss,
    and neither write drops the other's entries; a cache of another header ignores them."""
    from msdem.targets.pyscf_dft import SCFCache

    path, header = tmp_path / "c.json", {"setting": "a"}
    first, second = SCFCache(path, header), SCFCache(path, header)
    first.put("k1", {"energy_eV": 1.0})
    second.put("k2", {"energy_eV": 2.0})  # second never read k1 before writing
    assert second.get("k1") == {"energy_eV": 1.0} and first.get("k2") == {"energy_eV": 2.0}
    assert set(json.loads(path.read_text())["entries"]) == {"k1", "k2"}
    assert SCFCache(path, {"setting": "b"}).get("k1") is None
