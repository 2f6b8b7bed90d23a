"""Units and conversions. Internal units are LAMMPS `metal`: eV, Å, ps, amu, K.

Every conversion the package needs lives here, so no magic constant is scattered around.
"""

EV_PER_A3_TO_GPA = 160.21766208  # 1 eV/Å^3 in GPa
BAR_TO_GPA = 1.0e-4  # LAMMPS metal pressure unit (bar) in GPa
AMU_KG = 1.66053906660e-27  # atomic mass unit in kg
A3_M3 = 1.0e-30  # Å^3 in m^3
KB_EV_PER_K = 8.617333262e-5  # Boltzmann constant in eV/K
EV_J = 1.602176634e-19  # 1 eV in J (exact, SI 2019)
GPA_PA = 1.0e9  # 1 GPa in Pa
# (eV/Å)/amu -> Å/ps^2: (EV_J / 1e-10 m) / AMU_KG, times 1e10 Å/m, 1e-24 s^2/ps^2
FORCE_PER_MASS_TO_A_PER_PS2 = EV_J / AMU_KG * 1.0e-4  # 9648.53
MASS_SI_AMU = 28.0855  # standard atomic weight of silicon
PS_PER_FS = 1.0e-3  # femtoseconds to picoseconds
FS_PER_PS = 1.0e3  # picoseconds (1/THz) to femtoseconds
NM_PER_M = 1.0e9  # metres to nanometres (for plots and logs)
M_PER_NM = 1.0e-9  # nanometres to metres (scene sizes)
NS_PER_S = 1.0e9  # seconds to nanoseconds (for plots and logs)
EV_PER_A2_TO_J_M2 = EV_PER_A3_TO_GPA * GPA_PA * 1.0e-10  # 1 eV/Å^2 in J/m^2 (surface energies), 16.02


def density_kg_m3(mass_amu_total: float, volume_A3: float) -> float:
    """Mass density of `mass_amu_total` amu spread over `volume_A3` Å^3, in kg/m^3."""
    return mass_amu_total * AMU_KG / (volume_A3 * A3_M3)
