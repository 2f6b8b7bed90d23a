"""The exact small-strain answer of a scene: the same mesh, orientations, time step and drive, with each
element's stress from its rotated relaxed cubic stiffness (σ = C_e : ε, `LinearElasticLaw`).

A sample-coupled scene and its linear rerun differ only by what the atomic samples add to linear
elasticity: the physical nonlinearity (third-order constants, O(strain)) and the method's own
errors (relaxation tolerance, a warm start that lags). Run at two drive amplitudes, the physical
part scales with the amplitude and the rest does not; this is how the relaxation dead band was
measured (tests/sample/test_dead_band.py).

    >>> law = build_sample_law(params, n_elements, dem, seed, cubic)
    >>> res = run_wave(law, "plate", cells, size_nm, expected_speed_m_s=c)
    >>> ref = linear_wave(law, cubic, "plate", cells, size_nm, expected_speed_m_s=c)
    >>> res["measured_m_s"] / ref["measured_m_s"] - 1
"""

from __future__ import annotations

import numpy as np

from msdem.dem.model import LinearElasticLaw
from msdem.elasticity import rotated_cubic_stiffness_pa


class FixedSpeedLinearLaw(LinearElasticLaw):
    """`LinearElasticLaw` whose CFL wave speed (and, where given, the stiffness of the eigenvalue limit)
    is given: the DEM then picks the time step of the law it replaces (dt = dt_safety · altitude /
    max_wave_speed, or dt_safety · 2/ω_max of `dt_stiffness_pa`), bit for bit."""

    def __init__(self, stiffness_pa, density_kg_m3: float, max_wave_speed_m_s: float, dt_stiffness_pa=None):
        super().__init__(stiffness_pa, density_kg_m3)
        self.max_wave_speed_m_s = float(max_wave_speed_m_s)
        self.dt_stiffness_pa = dt_stiffness_pa

    def max_wave_speed(self) -> float:
        return self.max_wave_speed_m_s

    def small_strain_stiffness(self) -> np.ndarray:
        return self.c if self.dt_stiffness_pa is None else self.dt_stiffness_pa


def linear_reference_law(sample_law, cubic_gpa) -> FixedSpeedLinearLaw:
    """The small-strain law of a `SampleLaw`'s elements: C_e = Q_e·C(C11, C12, C44)·Q_e (cubic_gpa the
    relaxed constants in GPa, Q_e = sample_law.batch.rotations, the element's lattice rotation), its
    density, its CFL speed and the stiffness of its eigenvalue time step (the sample law's own)."""
    c = rotated_cubic_stiffness_pa(cubic_gpa, sample_law.batch.rotations)
    return FixedSpeedLinearLaw(c, sample_law.density_kg_m3, sample_law.max_wave_speed(),
                               dt_stiffness_pa=sample_law.small_strain_stiffness())


def linear_wave(sample_law, cubic_gpa, kind, cells, size_nm, **kwargs) -> dict:
    """`run_wave` with the linear reference law of `sample_law` (same keyword arguments as the
    sample-coupled run: same mesh, drive, dt; pass the same expected_speed_m_s)."""
    from msdem.scenes.core import run_wave

    kwargs.pop("checkpoint", None)
    kwargs.pop("vtu_dir", None)
    return run_wave(linear_reference_law(sample_law, cubic_gpa), kind, cells, size_nm, **kwargs)


def linear_tension(sample_law, cubic_gpa, cells, size_nm, **kwargs) -> dict:
    """`run_tension` with the linear reference law of `sample_law` (same keyword arguments)."""
    from msdem.scenes.core import run_tension

    kwargs.pop("checkpoint", None)
    return run_tension(linear_reference_law(sample_law, cubic_gpa), cells, size_nm, **kwargs)


def compare(measured: dict, reference: dict) -> dict:
    """Relative differences of wave speed, E (and absolute of ν) between a run and its linear rerun,
    with the time steps, which must be equal."""
    out = {"dt_s": measured["dt_s"], "dt_equal": bool(np.float64(measured["dt_s"]) == np.float64(reference["dt_s"]))}
    if "measured_m_s" in measured:
        out.update(speed_m_s=measured["measured_m_s"], reference_m_s=reference["measured_m_s"],
                   speed_rel=measured["measured_m_s"] / reference["measured_m_s"] - 1.0)
    if "E_GPa" in measured:
        out.update(E_GPa=measured["E_GPa"], reference_E_GPa=reference["E_GPa"],
                   E_rel=measured["E_GPa"] / reference["E_GPa"] - 1.0, nu=measured["nu"],
                   reference_nu=reference["nu"], nu_abs=measured["nu"] - reference["nu"])
    return out
