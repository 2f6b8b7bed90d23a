"""The thermal samples of a mesh (msdem/sample/thermal_batch.py): the batch is its samples (bit for bit),
resumes bit for bit from its state, and a rotated lattice under the rotated deformation gives the rotated
stress (eq. 7 frames) within the statistical error."""

import pickle

import numpy as np
import pytest

from msdem.crystal import diamond_fractional, random_rotation
from msdem.errors import InputError
from msdem.sample.thermal import ThermalSample, ThermalSettings, block_average, voigt_to_tensor
from msdem.sample.thermal_batch import ThermalBatch
from msdem.tersoff import PAPER_TABLE2

A_A = 5.4406  # the paper set's a(300 K) for n = 2 (benchmarks/thermal_expansion_vs_lammps.py)
D_LAT = np.array([[1.01, 0.004, 0.0], [0.0, 0.998, 0.0], [0.0, 0.003, 1.0]])
Z_MAX = 3.5  # per component of a 6-component check (tests/sample/test_thermal.py)


def _settings(**changes):
    base = ThermalSettings(temperature_K=300.0, dt_fs=1.0, damping_fs=100.0, equilibration_steps=500,
                           production_steps=1000, record_every=5, max_blocks=20, skin_A=1.0)
    return base.replace(**changes)


def test_batch_is_its_samples_and_resumes_bit_for_bit():
    rots = np.array([np.eye(3), random_rotation(np.random.default_rng(3))])
    batch = ThermalBatch(PAPER_TABLE2, rots, _settings(), cells=2, a_A=A_A, seed=5, sample_ids=[7, 9])
    d = np.array([D_LAT, np.eye(3)])
    first = batch.run(d)
    s1 = ThermalSample.new(PAPER_TABLE2, diamond_fractional(2), (rots[1] @ (2 * A_A * np.eye(3))).T, _settings(),
                           seed=5, sample_id=9)
    s1.deform((d[1] @ rots[1] @ (2 * A_A * np.eye(3))).T)
    assert np.array_equal(first.stress_GPa[1], s1.run().stress_GPa)
    saved = pickle.loads(pickle.dumps(batch.state_dict()))
    second = batch.run(d[::-1])
    again = ThermalBatch(PAPER_TABLE2, rots, _settings(), cells=2, a_A=A_A, seed=5, sample_ids=[7, 9])
    again.load_state_dict(saved)
    resumed = again.run(d[::-1])
    assert np.array_equal(second.stress_GPa, resumed.stress_GPa)
    assert np.array_equal(second.stress_error_GPa, resumed.stress_error_GPa)
    assert not np.array_equal(second.stress_GPa, first.stress_GPa)
    only = again.run(d, active=[False, True])
    assert np.all(only.stress_GPa[0] == 0) and only.active.tolist() == [False, True]


def test_rotated_lattice_gives_the_rotated_stress():
    """Sample 1 = sample 0's lattice rotated by Q under the rotated deformation Q·D·Qᵀ (the batch's eq. 7
    cells): its stress record rotated back, Qᵀ σ(t) Q, averages to sample 0's within the combined error."""
    q = random_rotation(np.random.default_rng(11))
    settings = _settings(equilibration_steps=3000, production_steps=20000)
    batch = ThermalBatch(PAPER_TABLE2, np.array([np.eye(3), q]), settings, cells=2, a_A=A_A, seed=2)
    cells = batch.cells(np.array([D_LAT, q @ D_LAT @ q.T]))
    assert np.allclose(cells[1], cells[0] @ q.T, atol=1e-12)  # the same sample, rotated
    rec = [ThermalSample.new(PAPER_TABLE2, diamond_fractional(2), cells[s], settings, seed=2, sample_id=s).run().record
           for s in range(2)]
    back = np.einsum("ai,tab,bj->tij", q, voigt_to_tensor(rec[1][:, :6]), q)
    voigt = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]
    avg = [block_average(rec[0][:, :6], max_blocks=20),
           block_average(np.stack([back[:, a, b] for a, b in voigt], axis=1), max_blocks=20)]
    comb = np.hypot(avg[0].error, avg[1].error)
    assert np.all(np.abs(avg[1].mean - avg[0].mean) < Z_MAX * comb), (avg[0].mean, avg[1].mean, comb)
    unrotated = block_average(rec[1][:, :6], max_blocks=20)
    assert np.any(np.abs(unrotated.mean - avg[0].mean) > Z_MAX * comb)  # the frames matter


def test_eight_atom_batch_is_refused():
    with pytest.raises(InputError, match="4 phonon wavevectors"):
        ThermalBatch(PAPER_TABLE2, np.eye(3)[None], _settings(), cells=1, a_A=A_A, seed=0)
