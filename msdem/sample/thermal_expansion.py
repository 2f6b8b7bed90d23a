"""The zero-stress lattice parameter a(T) of a thermal sample (issue 31, item 2: the reference state at T).

a(T) is where the time-averaged eq. 9 stress of the cubic n × n × n sample vanishes, ⟨σ⟩ = 0 (its
pressure p = −tr⟨σ⟩/3 = 0; the cubic symmetry makes ⟨σ⟩ isotropic): so that a body at rest at T carries
no thermal stress. Found by Newton steps on p(a) with the sample's bulk modulus,
a ← a·(1 + p/(3K)), one `ThermalSample` carried from step to step (eq. 7: the cell follows, the
peculiar velocities are kept, no re-equilibration from scratch); K is the static lattice's
(−V dp/dV at a₀ by central differences), which is close enough for Newton's convergence, and the last
step's error is the statistical error of p, δa/a = δp/(3K), reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msdem.crystal import diamond_cell, diamond_fractional
from msdem.sample.thermal import ThermalSample, ThermalSettings, block_average, integrated_autocorrelation_time
from msdem.tersoff.kernel import TersoffNumba
from msdem.tersoff.params import TersoffParams
from msdem.units import EV_PER_A3_TO_GPA


def static_pressure_GPa(params: TersoffParams, a_A: float) -> float:
    """Pressure (GPa) of the perfect diamond lattice at lattice parameter a (no internal relaxation: none by
    symmetry), from the kernel's virial: p = −tr W / (3V)."""
    pos, cell = diamond_cell(a_A, 1)
    _, _, virial = TersoffNumba(params).compute(pos, cell)
    return float(-np.trace(virial) / (3.0 * abs(np.linalg.det(cell))) * EV_PER_A3_TO_GPA)


def static_lattice(params: TersoffParams, *, a_guess_A: float, h: float = 1e-4) -> tuple[float, float]:
    """(a₀ Å, K GPa) of the static lattice: p(a₀) = 0 by Newton steps, K = −V dp/dV = −(a/3) dp/da there."""
    a = float(a_guess_A)
    k = 100.0
    for _ in range(50):
        dpda = (static_pressure_GPa(params, a * (1 + h)) - static_pressure_GPa(params, a * (1 - h))) / (2 * h * a)
        k = -a * dpda / 3.0
        step = static_pressure_GPa(params, a) / (3.0 * k)
        a *= 1.0 + step
        if abs(step) < 1e-13:
            break
    return a, k


@dataclass(frozen=True)
class LatticeAtT:
    """a(T) (Å) with its statistical error, the last window's pressure (GPa) and its error, the Newton
    history [(a Å, p GPa, δp GPa)], the static a₀ and K used, the blocks of the last window; and the sample's
    stress noise measured in that window at a(T): the standard deviation of the instantaneous eq. 9 stress
    (6,) GPa (Voigt order) and the integrated autocorrelation time of each component (6,) fs, so that a
    window of W fs has the error sigma_inst·sqrt(2 tau_int / W) (benchmarks/thermal_noise.py)."""

    a_A: float
    a_error_A: float
    pressure_GPa: float
    pressure_error_GPa: float
    history: list
    a0_static_A: float
    bulk_modulus_GPa: float
    blocks: int
    stress_inst_GPa: tuple = ()
    tau_int_fs: tuple = ()


class CrystalNotHeld(RuntimeError):
    """The sample's crystal does not hold at the temperature with this potential (no zero-stress a(T)): a
    physical outcome of the potential, which a scene reports instead of failing (msdem.scenes.run)."""


def zero_stress_lattice(params: TersoffParams, *, cells: int, settings: ThermalSettings, a_guess_A: float,
                        seed: int, max_iterations: int, rel_tol: float) -> LatticeAtT:
    """a(T) of the n = `cells` sample at settings.temperature_K: Newton steps a ← a(1 + p/(3K)) with one
    sample carried along, until a step is below `rel_tol` (relative) and below twice its own statistical
    error; returns the final a = a_last·(1 + p_last/(3K)) with error a·δp/(3K)."""
    a0, k = static_lattice(params, a_guess_A=a_guess_A)
    a = a0
    smp = ThermalSample.new(params, diamond_fractional(cells), cells * a * np.eye(3), settings, seed=seed,
                            sample_id=0)
    history = []
    for _ in range(max_iterations):
        out = smp.run(warn=False)
        pressure = block_average(-out.record[:, :3].mean(axis=1), max_blocks=settings.max_blocks)
        p, dp = float(pressure.mean[0]), float(pressure.error[0])
        history.append((a, p, dp))
        step = p / (3.0 * k)
        new_a = a * (1.0 + step)
        if abs(step) < rel_tol and abs(step) < 2.0 * dp / (3.0 * k):
            return LatticeAtT(a_A=new_a, a_error_A=new_a * dp / (3.0 * k), pressure_GPa=p, pressure_error_GPa=dp,
                              history=history, a0_static_A=a0, bulk_modulus_GPa=k, blocks=out.blocks,
                              stress_inst_GPa=tuple(float(x) for x in out.record[:, :6].std(axis=0)),
                              tau_int_fs=tuple(float(integrated_autocorrelation_time(out.record[:, c]))
                                               * settings.record_every * settings.dt_fs for c in range(6)))
        a = new_a
        smp.deform(cells * a * np.eye(3))
    (a_first, p_first, _), (a_last, p_last, dp_last) = history[0], history[-1]
    raise CrystalNotHeld(f"zero_stress_lattice: no a({settings.temperature_K:g} K) of the {8 * cells ** 3}-atom sample in "
                       f"{max_iterations} Newton steps: a went from {a_first:.5f} to {a_last:.5f} A while the pressure "
                       f"went from {p_first:.3g} to {p_last:.3g} +- {dp_last:.2g} GPa (a sample whose pressure stays "
                       "up as it expands is losing its crystal structure at this temperature with this potential)")
