"""Thermal samples (msdem/sample/thermal.py, issue 31): BAOAB Langevin MD of one periodic sample.

Checked: the refusal of 8-atom samples; the random stream's save/restore (bit for bit); the canonical
kinetic temperature, its fluctuation 2 T²/(3N − 3) and configurational equipartition at 300 K; the
harmonic limit at 30 K (⟨U − U₀⟩ and Var U of 3N − 3 harmonic modes); the cell update of eq. 7; and the
time-averaged eq. 9 stress of a deformed 64-atom sample at 300 K against LAMMPS NVT of the same cell
(fix nve + fix langevin ... zero yes, msdem/sample/thermal_reference.py) within the combined
block-averaging error, which the model without its kinetic term fails.
Every tolerance is a multiple of a block-averaging error measured in the same run.
"""

import pickle

import numpy as np
import pytest

from msdem.crystal import diamond_cell, diamond_fractional
from msdem.errors import InputError
from msdem.sample.thermal import (RECORD_COLUMNS, ThermalSample, ThermalSettings, block_average, normals,
                                  stream_key)
from msdem.tersoff import PAPER_TABLE2
from msdem.tersoff.kernel import TersoffNumba
from msdem.units import EV_PER_A3_TO_GPA, KB_EV_PER_K

A_A = 5.431
DEFORMATION = np.array([[1.01, 0.004, 0.0], [0.004, 1.0, -0.003], [0.0, -0.003, 1.0]])
"""1 % uniaxial along x plus small xy and yz shears."""
Z_MAX = 3.5
"""Largest |difference| / error per component of a several-component check (3 or 6 components): the chance
that one of 6 independent normal components exceeds 3.5 σ is 0.3 % (single quantities: 3 σ)."""


def _settings(**changes):
    base = ThermalSettings(temperature_K=300.0, dt_fs=1.0, damping_fs=100.0, equilibration_steps=3000,
                           production_steps=20000, record_every=5, max_blocks=20, skin_A=1.0)
    return base.replace(**changes)


def _sample(n=2, deformation=None, seed=3, **changes):
    _, cell = diamond_cell(A_A, n, deformation=deformation)
    return ThermalSample.new(PAPER_TABLE2, diamond_fractional(n), cell, _settings(**changes), seed=seed,
                             sample_id=0)


def test_eight_atom_sample_is_refused_64_accepted():
    with pytest.raises(InputError, match="4 phonon wavevectors"):
        _sample(n=1)
    assert len(_sample(n=2).state.positions_A) == 64


def test_normals_are_standard_and_counter_addressed():
    key = np.uint64(stream_key(1, 2))
    out = np.empty((50000, 2))
    nxt = normals(key, np.uint64(0), out)
    assert int(nxt) == out.size
    x = out.ravel()
    assert abs(x.mean()) < 4 / np.sqrt(x.size) and abs(x.var() - 1) < 4 * np.sqrt(2 / x.size)
    tail = np.empty((10, 2))
    normals(key, np.uint64(2 * 20000), tail)  # number c depends on (key, c) only
    assert np.array_equal(tail, out[20000:20010])
    assert stream_key(1, 2) != stream_key(1, 3) != stream_key(2, 2)


def test_save_restore_continues_bit_for_bit():
    smp = _sample(equilibration_steps=100, production_steps=400, record_every=1)
    smp.run()
    saved = pickle.loads(pickle.dumps(smp.state))  # as a checkpoint file holds it
    first = smp.run()
    resumed = ThermalSample(PAPER_TABLE2, saved, smp.settings)
    second = resumed.run()
    assert np.array_equal(first.record, second.record)
    assert np.array_equal(smp.state.positions_A, resumed.state.positions_A)
    assert np.array_equal(smp.state.velocities_A_ps, resumed.state.velocities_A_ps)
    assert smp.state.rng_counter == resumed.state.rng_counter and smp.state.steps == resumed.state.steps
    # and the stream matters: another counter gives another trajectory
    other = saved.copy()
    other.rng_counter += 2
    assert not np.array_equal(ThermalSample(PAPER_TABLE2, other, smp.settings).run().record, first.record)


def test_deform_maps_positions_affinely_and_keeps_velocities():
    smp = _sample(equilibration_steps=0, production_steps=200, record_every=1)
    smp.run()
    before = smp.state.copy()
    _, cell = diamond_cell(A_A, 2, deformation=DEFORMATION)
    smp.deform(cell)
    frac_before = before.positions_A @ np.linalg.inv(before.cell_A)
    assert np.allclose(smp.state.positions_A @ np.linalg.inv(cell), frac_before, atol=1e-12)
    assert np.allclose(smp.state.sites_A, diamond_fractional(2) @ cell, atol=1e-12)
    assert np.array_equal(smp.state.velocities_A_ps, before.velocities_A_ps)
    assert np.array_equal(smp.state.cell_A, cell)


def test_canonical_temperature_fluctuation_and_equipartition():
    """Exact canonical identities with 3N − 3 degrees of freedom (zero total momentum): ⟨T⟩ = T₀,
    Var T = 2 T₀²/(3N − 3), and ⟨Σ_i (u_i − ū)_α ∂U/∂x_iα⟩ = (N − 1) k_B T₀ per axis α (generalized
    equipartition, anharmonicity included)."""
    t0 = 300.0
    smp = _sample(deformation=DEFORMATION, production_steps=40000)
    out = smp.run()
    rec = out.record
    n = 64
    t = rec[:, RECORD_COLUMNS.index("temperature_K")]
    mean_t = block_average(t, max_blocks=20)
    assert abs(mean_t.mean[0] - t0) < 3 * mean_t.error[0], (mean_t.mean, mean_t.error)
    fluct = block_average((t - t.mean()) ** 2, max_blocks=20)
    expected_var = 2 * t0 ** 2 / (3 * n - 3)
    assert abs(fluct.mean[0] - expected_var) < 3 * fluct.error[0], (fluct.mean, fluct.error, expected_var)
    i = RECORD_COLUMNS.index("uf_x")
    uf = block_average(rec[:, i:i + 3], max_blocks=20)
    expected = (n - 1) * KB_EV_PER_K * t0
    assert np.all(np.abs(uf.mean - expected) < Z_MAX * uf.error), (uf.mean, uf.error, expected)  # 3 axes
    assert out.blocks_reliable and out.blocks >= 8


def test_harmonic_limit_potential_energy_mean_and_fluctuation():
    """At 30 K the crystal is harmonic to well below the statistical error: the 3N − 3 modes hold
    ⟨U − U₀⟩ = (3N − 3) k_B T/2 and Var U = (3N − 3) (k_B T)²/2 (U₀ the static lattice's energy)."""
    t0 = 30.0
    smp = _sample(temperature_K=t0, production_steps=40000)
    pos, cell = diamond_cell(A_A, 2)
    u0, _, _ = TersoffNumba(PAPER_TABLE2).compute(pos, cell)
    e = smp.run().record[:, RECORD_COLUMNS.index("energy_eV")] - u0
    dof = 3 * 64 - 3
    kt = KB_EV_PER_K * t0
    mean_e = block_average(e, max_blocks=20)
    assert abs(mean_e.mean[0] - dof * kt / 2) < 3 * mean_e.error[0], (mean_e.mean, mean_e.error, dof * kt / 2)
    var_e = block_average((e - e.mean()) ** 2, max_blocks=20)
    assert abs(var_e.mean[0] - dof * kt ** 2 / 2) < 3 * var_e.error[0], (var_e.mean, var_e.error)


@pytest.fixture(scope="module")
def nvt_pair():
    """Our averaged stress and LAMMPS NVT's of one deformed 64-atom sample at 300 K, 20 ps each, and the
    record of ours (the same settings on both sides: 1 fs, damping 100 fs, 3 ps equilibration)."""
    from msdem.sample.thermal_reference import lammps_nvt_stress

    s = _settings()
    smp = _sample(deformation=DEFORMATION)
    ours = smp.run()
    pos, cell = diamond_cell(A_A, 2, deformation=DEFORMATION)
    s_l, e_l, _, _ = lammps_nvt_stress(PAPER_TABLE2, pos, cell, max_blocks=s.max_blocks,
                                       temperature_K=s.temperature_K, dt_fs=s.dt_fs, damping_fs=s.damping_fs,
                                       equilibration_steps=s.equilibration_steps,
                                       production_steps=s.production_steps, record_every=s.record_every, seed=5,
                                       thermostat="langevin")
    return ours, s_l, e_l, cell


def test_stress_matches_lammps_nvt_within_statistical_error(nvt_pair):
    ours, s_l, e_l, _ = nvt_pair
    comb = np.sqrt(ours.stress_error_GPa ** 2 + e_l ** 2)
    assert np.all(comb < 0.02), comb  # the comparison resolves 0.02 GPa
    z = (ours.stress_GPa - s_l) / comb
    assert np.all(np.abs(z) < Z_MAX), (ours.stress_GPa, s_l, comb)


def test_stress_without_kinetic_term_fails_the_comparison(nvt_pair):
    """The model that drops the kinetic term of eq. 9 (here its isotropic part, (N − 1) k_B T_inst / V on
    the diagonal per record, whose mean is the whole term: the off-diagonal kinetic parts average to 0)."""
    ours, s_l, e_l, cell = nvt_pair
    vol = abs(np.linalg.det(cell))
    rec = ours.record.copy()
    kin = (64 - 1) * KB_EV_PER_K * rec[:, RECORD_COLUMNS.index("temperature_K")] / vol * EV_PER_A3_TO_GPA
    rec[:, :3] += kin[:, None]
    wrong = block_average(rec[:, :6], max_blocks=20)
    comb = np.sqrt(wrong.error[:3] ** 2 + np.diag(e_l) ** 2)
    z = (wrong.mean[:3] - np.diag(s_l)) / comb
    assert np.all(np.abs(z) > Z_MAX), z


def test_sample_stress_command_runs_the_thermal_sample(capsys):
    """`msdem sample-stress --temperature` gives the ThermalSample of the same cell, settings and seed (bit for
    bit), and refuses an 8-atom sample with the reason."""
    import json

    from msdem.cli import main

    pot = "config/potentials/paper_table2.tersoff"
    f = "1.01,0.004,0,0.004,1,-0.003,0,-0.003,1"
    argv = ["sample-stress", pot, "--F", f, "--cells", "2", "--a", str(A_A), "--temperature", "300", "--ps", "2",
            "--equilibration-ps", "0.5", "--seed", "9", "--json"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    settings = _settings(equilibration_steps=500, production_steps=2000)
    _, cell = diamond_cell(A_A, 2, deformation=DEFORMATION)
    direct = ThermalSample.new(PAPER_TABLE2, diamond_fractional(2), cell, settings, seed=9, sample_id=0).run()
    assert np.array_equal(np.array(res["stress_GPa"]), direct.stress_GPa)
    assert np.array_equal(np.array(res["stress_error_GPa"]), direct.stress_error_GPa)
    assert res["atoms"] == 64 and res["temperature_K"] == direct.temperature_K
    assert main(["sample-stress", pot, "--F", f, "--cells", "1", "--temperature", "300"]) == 2
    assert "4 phonon wavevectors" in capsys.readouterr().err


def test_block_error_is_the_spread_of_independent_runs():
    """The block-averaging error of a window's mean stress against the spread of the means of 10 independent
    windows (other seeds): spread²/error² ~ χ²₉/9, whose 99.9 % range puts the ratio in [0.4, 1.75]. The
    naive error (independent records, no blocks) is several times too small and fails the same check."""
    means, errors, naive = [], [], []
    for seed in range(10):
        out = _sample(seed=100 + seed, equilibration_steps=2000, production_steps=10000).run()
        p = out.record[:, :3].mean(axis=1)
        avg = block_average(p, max_blocks=20)
        means.append(avg.mean[0])
        errors.append(avg.error[0])
        naive.append(p.std(ddof=1) / np.sqrt(len(p)))
    spread = np.std(means, ddof=1)
    ratio = spread / np.sqrt(np.mean(np.square(errors)))
    assert 0.4 < ratio < 1.75, ratio
    assert spread / np.sqrt(np.mean(np.square(naive))) > 1.75
