"""The held-out error of a Tersoff set and its exact gradient in the parameters (JAX AD).

Properties the seven targets never see (config/reference/silicon_transferability.yaml):

    dE_sc, dE_beta_tin, dE_bcc, dE_fcc   E/atom minus diamond's, each at its relaxed volume
                                         (β-tin also relaxed in c/a), eV/atom
    gamma_100, gamma_111                 unrelaxed bulk-terminated surface energies, J/m²
    E_vac                                relaxed vacancy formation energy (216-atom cube), eV

With a nonlinear reference (fit.manifold.nonlinear_reference) the six relaxed third-order constants
C111 … C456 and B′ at a* join them (msdem.nonlinear.elastic_constants_fast), and, where its score has a
`curves` block, the nonlinear part σ_nn(ε) − M ε of the DFT record's uniaxial-strain curves
(msdem.nonlinear.nonlinear_values); the gradient by central differences in the parameters, each with an
absolute scale instead of |ref|.

H = Σ_k (w_k (calc_k − ref_k)/s_k)² / Σ_k w_k² over the references with weight > 0 (the Γ optical
phonon is not among them: for this functional form the targets C44⁰ and C44 fix it, so it cannot
change along the exact-fit family). sqrt(H) is the transferability score of
msdem.stability.transferability for the same entries.

Relaxations by the numba kernel, derivatives by the envelope theorem: a relaxed energy
E*(p) = min_x E(p, x) has dE*/dp = ∂E/∂p at x*(p), so each relaxed quantity is the JAX energy at the
relaxed geometry, differentiated in p with that geometry held. Diamond and the surfaces are taken
at the target lattice constant a*: on the exact-fit manifold (dE/da = 0 at a*) that is the
equilibrium. The relaxed geometries are kept in a `state` and warm-start the next evaluation.

The warm start makes H smooth along a walk, but β-tin then follows the branch it started on: where
that branch slides towards diamond (both default walks carried it to the c/a bound 0.80), the
tracked dE_beta_tin is no longer the screen's β-tin (the interior c/a minimum nearest 0.55,
msdem.stability.transferability.beta_tin). `screen_view` recomputes that one entry the screen's way;
the walk keeps its best point by that view (msdem.fit.manifold).
"""

from __future__ import annotations

import copy

import numpy as np

from msdem.tersoff import jax_energy  # noqa: F401  (float64)

K_PAD = 16  # neighbours per atom the JAX arrays are padded to (one compile per cell size)
HELDOUT_KEYS = ("dE_sc", "dE_beta_tin", "dE_bcc", "dE_fcc", "gamma_100", "gamma_111", "E_vac")
_VG = {}


def _value_and_grad():
    import jax

    if "f" not in _VG:
        _VG["f"] = jax.jit(jax.value_and_grad(jax_energy.tersoff_energy, argnums=0))
    return _VG["f"]


def energy_and_grad(p: np.ndarray, pos, cell, pbc=(True, True, True)):
    """(E in eV, dE/dp (14,)) of one configuration at fixed geometry (topology built here, no skin)."""
    from msdem.tersoff.kernel import NeighborList

    cutoff = float(p[10] + p[11])  # R + D
    pos = np.asarray(pos, float)
    cell = np.asarray(cell, float)
    nl = NeighborList(cutoff, 0.0)
    nl.update(pos, cell, np.asarray(pbc, bool))
    j, sh, m = jax_energy.padded_topology(nl)
    k = j.shape[1]
    if k > K_PAD:
        raise RuntimeError(f"more than {K_PAD} neighbours per atom ({k}): the structure is too dense")
    pad = K_PAD - k
    j = np.pad(j, ((0, 0), (0, pad)))
    sh = np.pad(sh, ((0, 0), (0, pad), (0, 0)))
    m = np.pad(m, ((0, 0), (0, pad)))
    e, g = _value_and_grad()(np.asarray(p, float), pos, cell, j, sh, m)
    return float(e), np.asarray(g)


def score_entries(reference: dict, nonlinear: dict | None = None) -> dict:
    """Every scored entry, {key: {value, weight, scale}}: the held-out references with weight > 0
    (scale |value|: relative errors) and the nonlinear entries with weight > 0 (`nonlinear`: the
    "entries" of msdem.nonlinear.load_nonlinear_reference; absolute scales)."""
    out = {k: {**reference[k], "scale": abs(reference[k]["value"])} for k in HELDOUT_KEYS
           if k in reference and reference[k]["weight"] > 0}
    out.update({k: r for k, r in (nonlinear or {}).items() if r["weight"] > 0})
    return out


def weighted_score(calc: dict, entries: dict) -> float:
    """sqrt(Σ (w (calc − value)/scale)² / Σ w²) over `entries` (score_entries): the held-out score of
    the walks, the trade-off front and the stability screen."""
    wsum = sum(r["weight"] ** 2 for r in entries.values())
    return float(np.sqrt(sum((r["weight"] * (calc[k] - r["value"]) / r["scale"]) ** 2
                             for k, r in entries.items()) / wsum))


def nonlinear_and_grad(params, a_star_A: float, keys, rel_step: float = 1e-4) -> tuple[dict, dict]:
    """({key: value}, {key: d value/dp (14,)}) of the scored nonlinear entries at a*: the relaxed third-order
    constants, B′ and the uniaxial-curve entries (msdem.nonlinear.nonlinear_values), the gradient by central
    differences in each of the free parameters (FREE_DEFAULT; relative step `rel_step`: the constants'
    round-off, ~4e-7 GPa, over 1e-4 of a parameter leaves ~1e-5 of the derivative, the O(step²) truncation
    less): 23 evaluations, about 0.1 s."""
    from msdem.nonlinear import nonlinear_values
    from msdem.tersoff.params import FREE_DEFAULT, LAMMPS_FIELDS

    keys = tuple(keys)
    calc = nonlinear_values(params, a_star_A, keys)
    grad = {k: np.zeros(len(LAMMPS_FIELDS)) for k in keys}
    x0 = params.vector(FREE_DEFAULT)
    for i, name in enumerate(FREE_DEFAULT):
        h = rel_step * max(abs(x0[i]), 1e-3)
        up, down = x0.copy(), x0.copy()
        up[i] += h
        down[i] -= h
        cu = nonlinear_values(params.with_vector(up, FREE_DEFAULT), a_star_A, keys)
        cd = nonlinear_values(params.with_vector(down, FREE_DEFAULT), a_star_A, keys)
        for k in keys:
            grad[k][LAMMPS_FIELDS.index(name)] = (cu[k] - cd[k]) / (2.0 * h)
    return calc, grad


class HeldOut:
    """H(params) and dH/dp; `reference` as msdem.stability.transferability.load_reference returns it,
    `nonlinear` as msdem.nonlinear.load_nonlinear_reference returns it (None: polytypes, surfaces and the
    vacancy only). Each entry counts w·(calc − ref)/scale, scale = |ref| unless the entry names one."""

    def __init__(self, reference: dict, a_star_A: float, vacancy_cells: int = 3, nonlinear: dict | None = None):
        self.ref = {k: reference[k] for k in HELDOUT_KEYS if k in reference and reference[k]["weight"] > 0}
        if not self.ref:
            raise ValueError("no held-out reference with weight > 0")
        self.nonlinear = {k: r for k, r in (nonlinear or {}).items() if r["weight"] > 0}
        self.entries = score_entries(reference, nonlinear)
        self.a = float(a_star_A)
        self.vacancy_cells = vacancy_cells
        # None: the vacancy relaxes up to 5000 iterations; a number: at most that many, and a relaxation left
        # above 1e-4 eV/Å raises (the trade-off front's trial points: msdem.fit.pareto.pareto_front)
        self.vacancy_max_iter = None
        # None: no limit; a number (Å): an iterate that moves an atom farther from the warm start raises (the front)
        self.vacancy_max_shift_A = None

    # -- relaxations (numba), warm-started from `state` ----------------------------------------
    def _relax(self, params, state: dict) -> dict:
        from scipy.optimize import minimize, minimize_scalar

        from msdem.crystal import diamond_cell
        from msdem.properties import relax_positions
        from msdem.stability import transferability as tr
        from msdem.tersoff.kernel import TersoffNumba

        eng = TersoffNumba(params)
        geo = {}
        for kind in ("sc", "bcc", "fcc"):
            sites = tr._CUBIC_SITES[kind]

            def e_of_v(v, sites=sites):
                a = (v * len(sites)) ** (1 / 3)
                return tr._energy_per_atom(eng, sites, a * np.eye(3))

            if kind in state:
                v0 = state[kind]
                res = minimize_scalar(e_of_v, bounds=(0.9 * v0, 1.1 * v0), method="bounded", options={"xatol": 1e-6})
                v = float(res.x)
                if min(abs(v - 0.9 * v0), abs(v - 1.1 * v0)) < 1e-3 * v0:  # left the window: a global scan
                    v = tr.cubic_structure(params, kind)["V_A3"]
            else:
                v = tr.cubic_structure(params, kind)["V_A3"]
            a = (v * len(sites)) ** (1 / 3)
            geo[kind] = (sites @ (a * np.eye(3)), a * np.eye(3))
            state[kind] = v

        def e_bt(x):
            v, ca = x
            a = (4.0 * v / ca) ** (1 / 3)
            return tr._energy_per_atom(eng, tr.BETA_TIN_SITES, np.diag([a, a, ca * a]))

        if "beta_tin" in state:
            v0, ca0 = state["beta_tin"]
            lo, hi = tr.BETA_TIN_CA_BOUNDS
            res = minimize(e_bt, [v0, ca0], method="L-BFGS-B", options={"ftol": 1e-14},
                           bounds=[(0.85 * v0, 1.15 * v0), (max(lo, ca0 - 0.05), min(hi, ca0 + 0.05))])
            v, ca = (float(x) for x in res.x)
        else:
            bt = tr.beta_tin(params)
            v, ca = bt["V_A3"], bt["c_over_a"]
        a = (4.0 * v / ca) ** (1 / 3)
        cell = np.diag([a, a, ca * a])
        geo["beta_tin"] = (tr.BETA_TIN_SITES @ cell, cell)
        state["beta_tin"] = (v, ca)
        # vacancy: relaxed positions at fixed cell n³ a*
        pos, cell = diamond_cell(self.a, self.vacancy_cells)
        start = state.get("vacancy")
        if start is None:
            start = np.delete(pos, 0, 0) + 0.02 * np.random.default_rng(1).normal(size=(len(pos) - 1, 3))
        relaxed = relax_positions(lambda x: eng.compute(x, cell)[:2], start, fmax_eV_A=1e-5,
                                  max_iter=self.vacancy_max_iter or 5000,
                                  max_shift_A=self.vacancy_max_shift_A if "vacancy" in state else None)
        if self.vacancy_max_iter is not None:  # a runaway (the vacancy far from its warm start) is refused
            force = float(np.max(np.abs(eng.compute(relaxed, cell)[1][1:])))
            if force > 1e-4:
                raise RuntimeError(f"vacancy relaxation: force {force:.3g} eV/Å left after {self.vacancy_max_iter} "
                                   "iterations")
        state["vacancy"] = relaxed
        geo["vacancy"] = (relaxed, cell)
        geo["perfect"] = (pos, cell)
        return geo

    def evaluate(self, params, state: dict | None = None):
        """(H, dH/dp (14,), {key: calc}, new state)."""
        from msdem.crystal import PRIM_CELL, PRIM_SITES
        from msdem.stability import transferability as tr
        from msdem.units import EV_PER_A2_TO_J_M2

        state = copy.deepcopy(state) if state else {}
        p = np.asarray(params.as_array(), float)
        geo = self._relax(params, state)
        calc, grad = {}, {}
        e_d, g_d = energy_and_grad(p, self.a * PRIM_SITES, self.a * PRIM_CELL)
        e_d, g_d = e_d / 2.0, g_d / 2.0
        for kind in ("sc", "bcc", "fcc", "beta_tin"):
            pos, cell = geo[kind]
            e, g = energy_and_grad(p, pos, cell)
            n = len(pos)
            calc[f"dE_{kind}"] = e / n - e_d
            grad[f"dE_{kind}"] = g / n - g_d
        for miller in ("100", "111"):
            key = f"gamma_{miller}"
            if key not in self.ref:
                continue
            sl = state.get(("slab", miller))
            if sl is None:
                sl = tr.surface_slab(self.a, miller)
                state[("slab", miller)] = sl
            eb, gb = energy_and_grad(p, sl["pos"], sl["cell"])
            es, gs = energy_and_grad(p, sl["slab"], sl["slab_cell"], (True, True, False))
            f = EV_PER_A2_TO_J_M2 / (2.0 * sl["area_A2"])
            calc[key] = (es - eb) * f
            grad[key] = (gs - gb) * f
        ev, gv = energy_and_grad(p, *geo["vacancy"])
        ep, gp = energy_and_grad(p, *geo["perfect"])
        n = len(geo["perfect"][0])
        calc["E_vac"] = ev - (n - 1) / n * ep
        grad["E_vac"] = gv - (n - 1) / n * gp
        if self.nonlinear:
            c3, g3 = nonlinear_and_grad(params, self.a, tuple(self.nonlinear))
            calc.update(c3)
            grad.update(g3)
        entries = self.entries
        wsum = sum(r["weight"] ** 2 for r in entries.values())
        h, dh = 0.0, np.zeros_like(p)
        for k, r in entries.items():
            rel = (calc[k] - r["value"]) / r["scale"]
            h += r["weight"] ** 2 * rel * rel / wsum
            dh += 2.0 * r["weight"] ** 2 * rel / r["scale"] * grad[k] / wsum
        return float(h), dh, calc, state

    def screen_view(self, params, calc: dict) -> dict:
        """`calc` with dE_beta_tin relaxed afresh as the screen relaxes it (0.2 s; numba energies,
        equal to the JAX ones to round-off): the values the stability screen will score."""
        from msdem.crystal import PRIM_CELL, PRIM_SITES
        from msdem.stability import transferability as tr
        from msdem.tersoff.kernel import TersoffNumba

        if "dE_beta_tin" not in calc:
            return dict(calc)
        e_d = TersoffNumba(params).compute(self.a * PRIM_SITES, self.a * PRIM_CELL)[0] / 2.0
        return {**calc, "dE_beta_tin": float(tr.beta_tin(params)["E_eV_atom"] - e_d)}

    def score(self, calc: dict) -> float:
        """sqrt(H) from a {key: calc} table (every scored entry)."""
        return weighted_score(calc, self.entries)

    def polytype_score(self, calc: dict) -> float:
        """The score over the polytypes, surfaces and the vacancy alone (without the nonlinear entries)."""
        return weighted_score(calc, score_entries(self.ref))
