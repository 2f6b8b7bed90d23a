"""The report's finite-strain part (issue 17) and the velocity field on the body: built from small fixture
runs (a polycrystal tension summary, a single-crystal tension and a shock with their lammps_reference.json,
and a real plate wave of a linear law on an 8x2x2 mesh, whose .nc the scene writer produced), checked on
what the figures draw and the numbers the tables and summary.json carry, not only on files existing."""

import json

import numpy as np
import pytest

from msdem.errors import InputError
from msdem.report import fields
from msdem.report import finite_strain as fs
from msdem.tersoff.params import LAMMPS_FIELDS, PAPER_TABLE2

RHO = 2329.0
C_PA, D_PA = 165e9, -600e9  # fixture uniaxial-strain curve σ = Cε + Dε² (stiffening in compression)
BOUNDS = {k: {"E_GPa": 160.0, "nu": 0.22, "G_GPa": 65.0, "B_GPa": 97.0}
          for k in ("voigt", "reuss", "hill", "hs_lower", "hs_upper", "self_consistent")}
THEORY = {k: {"plate": 9000.0, "rod": 8300.0, "shear": 5300.0} for k in BOUNDS}


def sigma_tension_gpa(e):
    """Fixture uniaxial-stress curve (a cubic: the report's cubic spline reproduces it exactly)."""
    return 130.0 * e - 300.0 * e**2 + 500.0 * e**3


def lateral(e):
    return -0.28 * e + 0.4 * e**2


def _common(s, name, kind, elements=96):
    return {"scene": name, "kind": kind, "elements": elements, "wall_s": 2.0, "density_kg_m3": RHO,
            "bounds": BOUNDS, "theory_bounds_m_s": THEORY, "theory_m_s": THEORY["self_consistent"], **s}


@pytest.fixture(scope="module")
def plate_run():
    """A real plate wave (linear isotropic law, 8x2x2 cells), its .nc written by the scene writer."""
    from msdem.dem.model import LinearElasticLaw
    from msdem.scenes.core import run_wave

    law = LinearElasticLaw.isotropic(160e9, 0.22, RHO)
    return run_wave(law, "plate", (8, 2, 2), (80, 20, 20), expected_speed_m_s=8856.0, ramp_elements=2)


DEV = np.array([0.0, 0.01, -0.02, 0.03, 0.0, 0.06, -0.01])  # scene − reference at the scene's strains (GPa)
STRAINS = np.array([0.0, 0.01, 0.02, 0.04, 0.06, 0.08, -0.02])


def _write_run(tmp, plate_run, shock_extra=None, tension_ref=None):
    from msdem.scenes.netcdf import write_wave_nc

    table1 = {"a0": 5.431, "Ec": -4.63, "B": 99.0, "C_prime": 51.0, "C11": 167.0, "C12": 65.0, "C44_0": 106.0, "C44": 81.0}
    keys = ("Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44")
    (tmp / "targets.json").write_text(json.dumps({"values": table1}))
    fit = {"loss": 1e-25, "rms_rel_error": 1e-12, "paper_loss": 1e-3, "paper_rms_rel_error": 0.03,
           "properties": {k: table1[k] for k in keys},
           "parameters": {k: getattr(PAPER_TABLE2, k) for k in LAMMPS_FIELDS}, "family": {"distinct_exact_candidates": 1, "starts": 1}}
    (tmp / "fit.json").write_text(json.dumps(fit))
    (tmp / "props.json").write_text(json.dumps({**table1, "potential": "config/potentials/paper_table2.tersoff"}))
    dirs = {n: tmp / n for n in ("poly", "crystal_tension_100", "plate", "shock_100")}
    for d in dirs.values():
        d.mkdir()
    import xarray as xr

    # a polycrystal tension (the existing path) and a single-crystal one with its LAMMPS reference
    (dirs["poly"] / "summary.json").write_text(json.dumps(_common(
        {"E_GPa": 160.0, "nu": 0.22, "lateral_stress_max_GPa": 1e-6, "linear_mesh": {"E_GPa": 160.5, "nu": 0.2205}},
        "poly", "tension")))
    for d in (dirs["poly"], dirs["crystal_tension_100"]):
        xr.Dataset({"stress_xx": ("increment", [0.0, 0.16]), "volume_change": ("increment", [0.0, 5.6e-4])},
                   coords={"strain": ("increment", [0.0, 1e-3])}).to_netcdf(d / f"{d.name}.nc")
    (dirs["crystal_tension_100"] / "summary.json").write_text(json.dumps(_common(
        {"orientation": [1, 0, 0], "strain": STRAINS.tolist(), "stress_xx_GPa": (sigma_tension_gpa(STRAINS) + DEV).tolist(),
         "lateral_strain": (lateral(STRAINS) + 1e-5).tolist(), "E_GPa": 130.0, "nu": 0.28, "lateral_stress_max_GPa": 1e-4,
         "linear_mesh": {"E_GPa": 130.0, "nu": 0.28}}, "crystal_tension_100", "tension")))
    e_ref = np.linspace(-0.03, 0.09, 13)
    ref = tension_ref or {"orientation": [1, 0, 0], "strain": e_ref.tolist(),
                          "stress_xx_GPa": sigma_tension_gpa(e_ref).tolist(), "lateral_strain": lateral(e_ref).tolist()}
    (dirs["crystal_tension_100"] / "lammps_reference.json").write_text(json.dumps(ref))
    # the real plate run, as a polycrystal plate scene and (its arrivals) as a shock
    for name in ("plate", "shock_100"):
        write_wave_nc(dirs[name] / f"{name}.nc", plate_run, {})
    wave = {"measured_m_s": plate_run["measured_m_s"], "probe_x_m": plate_run["probe_x_m"],
            "arrival_s": plate_run["arrival_s"], "linear_reference_m_s": plate_run["measured_m_s"],
            "linear_reference_rel": 0.0, "velocity_m_s": 1.0, "strain_behind_front": -1.1e-4, "front": "half_amplitude"}
    (dirs["plate"] / "summary.json").write_text(json.dumps(_common(wave, "plate", "plate")))
    v = 300.0
    e_rh = hugoniot_by_roots(v)
    shock = {**wave, "orientation": [1, 0, 0], "velocity_m_s": v, "strain_behind_front": e_rh * 1.01,
             "rankine_hugoniot_m_s": v / abs(e_rh), "linear_m_s": float(np.sqrt(C_PA / RHO)), "front": "momentum",
             "momentum_front_m_s": plate_run["measured_m_s"], "half_amplitude_m_s": 8123.4, **(shock_extra or {})}
    (dirs["shock_100"] / "summary.json").write_text(json.dumps(_common(shock, "shock_100", "plate")))
    e_u = np.linspace(-0.06, 0.02, 9)
    (dirs["shock_100"] / "lammps_reference.json").write_text(json.dumps(
        {"orientation": [1, 0, 0], "strain": e_u.tolist(), "stress_xx_GPa": ((C_PA * e_u + D_PA * e_u**2) / 1e9).tolist()}))
    return list(dirs.values())


def hugoniot_by_roots(v):
    """The fixture curve's Hugoniot strain, independently: ε²(C + Dε) = ρ v², the compressive real root."""
    roots = np.roots([D_PA, C_PA, 0.0, -RHO * v**2])
    return float(max(r.real for r in roots if abs(r.imag) < 1e-12 and -0.1 < r.real < 0))


def _build(tmp, dirs, out="out", workers=1):
    from msdem.report.build import build_report

    return build_report(tmp / "targets.json", tmp / "fit.json", tmp / "props.json", "config/reference/silicon.yaml",
                        dirs, tmp / out, workers=workers)


def test_report_drawn_by_two_processes_is_the_one_drawn_by_one(tmp_path, plate_run):
    """`msdem report --threads 2` (the waves' figures in a second process): the same files, byte for byte."""
    dirs = _write_run(tmp_path, plate_run)
    one, two = _build(tmp_path, dirs, "one"), _build(tmp_path, dirs, "two", workers=2)
    assert one == two
    names = sorted(f.name for f in (tmp_path / "one").iterdir())
    assert names == sorted(f.name for f in (tmp_path / "two").iterdir()) and "field_plate.png" in names
    for name in names:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes(), name


def test_report_has_the_finite_strain_sections_figures_and_summary_keys(tmp_path, plate_run):
    summary = _build(tmp_path, _write_run(tmp_path, plate_run))
    out = tmp_path / "out"
    md = (out / "report.md").read_text()
    for f in ("crystal_tension.png", "shock_shock_100.png", "wave_shock_100.png", "field_shock_100.png",
              "wave_plate.png", "field_plate.png", "stress_strain.png"):
        assert (out / f).stat().st_size > 10_000 and f"![{f}]({f})" in md, f
    assert fields.caption("field_plate.png") in md and fs.caption("shock_shock_100.png") in md
    assert "## Single crystal, finite strain: uniaxial stress against LAMMPS" in md
    assert "## Single crystal shocks against Rankine–Hugoniot" in md
    # the single crystals stay out of the polycrystal table, the polycrystal scenes stay in it
    assert "E (GPa), poly (96 el.)" in md and "crystal_tension_100 (96 el.)" not in md
    assert "plate speed (m/s), plate" in md and "shock_100 (96 el.)" not in md
    t = summary["scenes"]["crystal_tension_100"]
    assert t["stress_dev_max_GPa"] == pytest.approx(0.06, abs=1e-9)
    rel = np.abs(DEV[1:]) / np.abs(sigma_tension_gpa(STRAINS[1:]))  # σ(0) = 0: no relative deviation there
    assert t["stress_dev_max_rel"] == pytest.approx(rel.max(), rel=1e-9)
    # within max(0.5 %·|σ|, 0.05 GPa): all but the 0.06 GPa point (σ(8 %) = 8.736 GPa: 0.5 % is 0.044 GPa)
    assert (t["stress_points"], t["stress_points_within"]) == (7, 6)
    assert t["lateral_strain_dev_max"] == pytest.approx(1e-5, rel=1e-6)
    assert (t["strain_min"], t["strain_max"], t["orientation"]) == (-0.02, 0.08, [1, 0, 0])
    assert "| +8.000 | 8.7960 | 8.7360 | +0.06000 |" in md  # the per-point table: scene, LAMMPS, Δσ
    s = summary["scenes"]["shock_100"]
    e_rh = hugoniot_by_roots(300.0)
    assert s["strain_rankine_hugoniot"] == pytest.approx(e_rh, rel=1e-9)
    assert s["rankine_hugoniot_lammps_m_s"] == pytest.approx(300.0 / abs(e_rh), rel=1e-9)
    assert s["rankine_hugoniot_rel"] == pytest.approx(plate_run["measured_m_s"] * abs(e_rh) / 300.0 - 1, rel=1e-9)
    assert s["linear_rel"] == pytest.approx(plate_run["measured_m_s"] / np.sqrt(C_PA / RHO) - 1, rel=1e-9)
    assert s["measured_m_s"] == plate_run["measured_m_s"] and s["orientation"] == [1, 0, 0]
    assert s["front"] == "momentum" and "| momentum | " in md and "| 8123.4 (half amplitude) |" in md
    assert "measured_m_s" in summary["scenes"]["plate"] and "rankine_hugoniot_m_s" not in summary["scenes"]["plate"]


def test_shock_figure_lines_have_the_rh_and_linear_slopes_through_one_intercept(tmp_path, plate_run):
    dirs = _write_run(tmp_path, plate_run)
    s = json.loads((dirs[3] / "summary.json").read_text())
    row, series = fs.shock_row(s, dirs[3])
    lines = fs.front_lines(row, series)  # what fig_shock draws (the report test renders it)
    t0 = lines["t0_s"]
    u, b = np.polyfit(plate_run["arrival_s"], plate_run["probe_x_m"], 1)
    assert t0 == pytest.approx(-b / u, rel=1e-12)
    for key, speed in (("rankine_hugoniot", s["rankine_hugoniot_m_s"]), ("linear", s["linear_m_s"])):
        tt, xx = lines[key]
        slope, icpt = np.polyfit(tt, xx, 1)
        assert slope == pytest.approx(speed, rel=1e-9)
        assert -icpt / slope == pytest.approx(t0, rel=1e-9)  # through the measured fit's time intercept
        assert tt.min() <= min(plate_run["arrival_s"]) and tt.max() >= max(plate_run["arrival_s"])


def test_velocity_field_is_drawn_from_the_stored_mesh_and_frames(tmp_path, plate_run):
    from msdem.scenes.core import scene_mesh
    from msdem.scenes.netcdf import write_wave_nc

    nc = tmp_path / "plate.nc"
    write_wave_nc(nc, plate_run, {})
    field = fields.load_field(nc)
    frames = plate_run["frames"]
    assert len(field["time_s"]) == 2 and field["velocity_m_s"].shape == (2, 36, 3)  # 9x2x2 nodes, y and z periodic
    assert np.array_equal(field["velocity_m_s"][:, :, 0], np.array([f["velocity_m_s"] for f in frames]))
    mesh = scene_mesh("plate", (8, 2, 2), (80, 20, 20))
    assert np.allclose(field["vertices_m"], mesh.vertex_positions()) and np.array_equal(field["tets"], mesh.tets)
    summary = {"kind": "plate", "arrival_s": plate_run["arrival_s"], "probe_x_m": plate_run["probe_x_m"]}
    fig, drawn = fields.field_figure("plate", summary, field)
    # the faces turned to the viewer: front y = 0 (8x2 squares), top z = 20 nm (8x2), end x = 80 nm (2x2), 2 triangles each
    assert drawn["faces"].shape == (2 * (16 + 16 + 4), 3, 3)
    on = lambda ax, v: np.all(np.isclose(drawn["faces"][:, :, ax], v, atol=1e-12), axis=1)  # noqa: E731
    assert (on(1, 0.0).sum(), on(2, 20e-9).sum(), on(0, 80e-9).sum()) == (32, 32, 8)
    # each face coloured by the mean x velocity of its nodes, found by position (y, z modulo the 20 nm period)
    node = {tuple(np.round(p * 1e10).astype(int)): i for i, p in enumerate(mesh.nodes)}
    wrapped = drawn["faces"].copy()
    wrapped[..., 1:] = np.mod(np.round(wrapped[..., 1:] * 1e10), 200) / 1e10
    idx = np.array([[node[tuple(np.round(p * 1e10).astype(int))] for p in f] for f in wrapped])
    assert np.allclose(drawn["face_value"], field["velocity_m_s"][:, idx, 0].mean(axis=2), rtol=1e-12, atol=0)
    assert np.ptp(drawn["face_value"][1]) > 0.5  # the front is on the body: the colours vary (v0 = 1 m/s)
    assert np.allclose(drawn["front_x_m"], u := np.polyval(np.polyfit(plate_run["arrival_s"], plate_run["probe_x_m"], 1),
                                                          field["time_s"]))
    assert u[1] > u[0] > 0
    import matplotlib.pyplot as plt

    plt.close(fig)
    assert fields.drive_component("shear") == 1 and fields.drive_component("rod") == 0


def test_boundary_of_a_non_periodic_box_is_its_six_sides():
    from msdem.dem.mesh import box_mesh

    mesh = box_mesh((3, 2, 2), (3.0, 2.0, 2.0))
    tri_node, tri_pos, normal = fields.boundary_triangles(mesh.vertex_positions(), mesh.tets)
    assert len(tri_node) == 2 * 2 * (3 * 2 + 3 * 2 + 2 * 2)
    centre = tri_pos.mean(axis=1) - np.array([1.5, 1.0, 1.0])
    assert np.all(np.einsum("tk,tk->t", normal, centre) > 0)  # outward
    assert np.allclose(np.abs(normal).max(axis=1), 1.0)  # axis-aligned sides


def test_a_field_less_nc_gives_no_field_figure(tmp_path, plate_run):
    from msdem.scenes.netcdf import write_wave_nc

    old = {**plate_run, "frames": [{k: v for k, v in f.items() if k != "velocity_xyz_m_s"} for f in plate_run["frames"]]}
    write_wave_nc(tmp_path / "old.nc", old, {})
    assert fields.load_field(tmp_path / "old.nc") is None
    assert fields.fig_field("old", {"kind": "plate"}, tmp_path / "old.nc", tmp_path) is None


def test_bad_references_are_refused_with_the_key(tmp_path, plate_run):
    dirs = _write_run(tmp_path, plate_run)
    (dirs[1] / "lammps_reference.json").unlink()
    with pytest.raises(InputError, match="crystal_tension_100/lammps_reference.json: not found"):
        _build(tmp_path, dirs)
    short = tmp_path / "short"
    short.mkdir()
    e = np.linspace(0.0, 0.05, 6)  # does not reach the scene's 8 % nor its −2 %
    dirs = _write_run(short, plate_run, tension_ref={"orientation": [1, 0, 0], "strain": e.tolist(),
                                                      "stress_xx_GPa": sigma_tension_gpa(e).tolist(),
                                                      "lateral_strain": lateral(e).tolist()})
    with pytest.raises(InputError, match=r"strain .* lies outside the reference's range"):
        _build(short, dirs)
    bad = tmp_path / "bad"
    bad.mkdir()
    dirs = _write_run(bad, plate_run, shock_extra={"velocity_m_s": 3000.0})
    with pytest.raises(InputError, match="does not reach the strain of a 3000 m/s piston"):
        _build(bad, dirs)
    worse = tmp_path / "worse"
    worse.mkdir()
    dirs = _write_run(worse, plate_run, shock_extra={"linear_m_s": "fast"})
    with pytest.raises(InputError, match="'linear_m_s' must be a finite number"):
        _build(worse, dirs)


def test_docs_scene_table_shows_single_crystals_against_their_own_references():
    """docs/results.md's scene table: a crystal tension against LAMMPS and a shock against Rankine–Hugoniot,
    not against the polycrystal's estimates and the paper's polycrystal references."""
    from msdem.report import docs

    src = {"reference": {"macroscale": {"polycrystal_E_GPa": {"value": 160.0}, "polycrystal_nu": {"value": 0.22},
                                         "sound_speed_m_s": {"plate": {"value": 8850.0}}}},
           "baseline": {"values": {"bounds.self_consistent.E_GPa": 164.72, "bounds.self_consistent.nu": 0.22269,
                                   "scenes.crystal_tension_100.E_GPa": 129.68, "scenes.crystal_tension_100.nu": 0.2823,
                                   "scenes.crystal_tension_100.stress_dev_max_GPa": 1.65e-4,
                                   "scenes.shock_100.measured_m_s": 8534.3, "scenes.shock_100.rankine_hugoniot_m_s": 8691.7,
                                   "scenes.shock_100.rankine_hugoniot_rel": -0.0181,
                                   "scenes.shock_100.linear_reference_rel": 0.0244}}}
    table = docs.table_scenes(src)
    assert "| `crystal_tension_100` | E 129.68 GPa, ν 0.2823 | – | LAMMPS σ_xx(ε): max \\|Δσ\\| 1.65e-04 GPa | – |" in table
    assert "| `shock_100` | 8534 m/s | +2.4e-02 | Rankine–Hugoniot 8692 m/s (−1.810 %) | – |" in table
    assert "164.72" not in table and "8850" not in table


def test_captions_name_their_own_figures_only():
    assert "wave_plate.png" in fields.caption("field_plate.png") and fields.caption("wave_plate.png") is None
    assert "Rankine–Hugoniot" in fs.caption("shock_shock_100.png") and "LAMMPS" in fs.caption("crystal_tension.png")
    assert fs.caption("stress_strain.png") is None and fs.caption("field_plate.png") is None


def test_third_order_model_beside_the_crystal_tension_curves(tmp_path):
    """The [100] third-order model of the figure: zero at zero strain, its slope the uniaxial-stress modulus
    C11 − 2 C12²/(C11 + C12) of the targets, curved as experiment's C111, C112, C123 say (stiffer in
    tension than compression for silicon); none without a nonlinear reference."""
    import numpy as np

    from msdem.report.finite_strain import fig_crystal_tension, third_order_model_100

    targets = {"C11": 167.0, "C12": 65.0, "C44": 81.0}
    strains = np.array([-0.05, -1e-5, 0.0, 1e-5, 0.05])
    m = third_order_model_100(targets, "config/reference/silicon_nonlinear_experiment.yaml", strains)
    s = m[0]["stress_xx_GPa"]
    assert s[2] == 0.0
    assert (s[3] - s[1]) / 2e-5 == pytest.approx(167.0 - 2 * 65.0**2 / (167.0 + 65.0), rel=1e-6)
    assert s[4] > -s[0] > 0.0  # experiment's constants: the secant modulus is larger in tension
    # the DFT record's curve (the reference's dft_record): its own C11, C12 set the slope, and its C111 < 0
    # bends it the same way as experiment's
    from msdem.nonlinear import load_dft_record

    c2 = load_dft_record("config/reference/silicon_nonlinear_pyscf.json")["second_order_GPa"]
    assert len(m) == 2 and m[0]["label"] == "experiment" and m[1]["label"].startswith("DFT record")
    d = m[1]["stress_xx_GPa"]
    assert (d[3] - d[1]) / 2e-5 == pytest.approx(c2["C11"] - 2 * c2["C12"] ** 2 / (c2["C11"] + c2["C12"]), rel=1e-6)
    assert d[4] > -d[0] > 0.0
    assert third_order_model_100(targets, "", strains) is None
    ref = {"strain": [-0.05, 0.0, 0.05], "stress_xx_GPa": [-6.0, 0.0, 6.5], "lateral_strain": [0.01, 0.0, -0.01],
           "orientation": [1, 0, 0]}
    series = {"reference": {k: np.asarray(v) if k != "orientation" else v for k, v in ref.items()},
              "strain": np.array([0.05]), "stress_xx_GPa": np.array([6.4]), "lateral_strain": np.array([-0.01])}
    assert fig_crystal_tension({"crystal_tension_100": series}, tmp_path, m) == "crystal_tension.png"
    assert (tmp_path / "crystal_tension.png").stat().st_size > 1000
