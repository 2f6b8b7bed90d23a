"""The fit's loss (the paper's eq. 13) over the free Tersoff parameters, with exact AD gradients.

L = 1/Σw · ( w_Ec ((Ec − Ec*)/Ec*)² + w_grad (∂E/∂a|a*)² + Σ_P w_P ((P − P*)/P*)² ),
P ∈ {B, C′, C11, C12, C44, C44⁰}, all evaluated at a = a* (∂E/∂a in eV/Å per atom).

Optimizer variables u: ln(value) for the positive parameters (A, B, λ1, λ2, β, n, γ, c, d) and the
value itself for λ3 and cos θ0, so the very different scales of the parameters (β of Tersoff's
Si(C) is 1e-6, c is 1e5) are handled evenly.

Degeneracy: ζ is linear in γ and b depends on β and ζ only through βζ, so E depends on β and γ
only through the product βγ. With both free, ln β + ln γ is an exactly flat direction of the loss;
`LossFunction` therefore drops γ from the optimizer variables (held at its start value, default 1
as in LAMMPS's Si(B)/Si(C)) and the fitted β stands for βγ. `identifiability` finds such flat
directions numerically from the Jacobian of the residuals.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from msdem.errors import InputError
from msdem.properties import model_for
from msdem.tersoff import jax_energy  # noqa: F401  (float64)
from msdem.tersoff.params import FREE_DEFAULT, LAMMPS_FIELDS, TersoffParams

RESIDUAL_KEYS = ("Ec", "grad", "B", "C_prime", "C11", "C12", "C44_0", "C44")
PROPERTY_KEYS7 = ("Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44")
LOG_PARAMS = {"A", "B", "lam1", "lam2", "beta", "n", "gamma", "c", "d"}
# index of each property in DiamondModel.property_vector: (Ec, dE/da, B, C′, C11, C12, C44⁰, C44)
_PV_INDEX = {"Ec": 0, "grad": 1, "B": 2, "C_prime": 3, "C11": 4, "C12": 5, "C44_0": 6, "C44": 7}

#: the box random starts are drawn from (the physical L-BFGS-B bounds are the config's fit.bounds)
DEFAULT_START_BOUNDS = {
    "A": (1000.0, 6000.0), "B": (50.0, 400.0), "lam1": (2.2, 3.8), "lam2": (1.0, 2.0), "lam3": (0.0, 2.0),
    "beta": (1e-3, 2.0), "n": (0.5, 10.0), "gamma": (1.0, 1.0), "c": (1.0, 100.0), "d": (1.0, 20.0),
    "costheta0": (-0.8, 0.2),
}


def to_u(name: str, value):
    return np.log(value) if name in LOG_PARAMS else value


def from_u(name: str, u):
    import jax.numpy as jnp

    return jnp.exp(u) if name in LOG_PARAMS else u


@dataclasses.dataclass
class LossFunction:
    """eq. 13 as a function of the optimizer variables u (see module docstring).

    targets: dict with the 8 keys of targets.json values; weights: one per residual key; free: names
    of the parameters to fit; base: the TersoffParams that supplies the fixed values; bounds: the
    physical (lower, upper) of each parameter. `msdem.fit.run.loss_spec` builds them from the config.
    """

    targets: dict
    base: TersoffParams
    free: tuple
    weights: dict
    bounds: dict

    def __post_init__(self):
        import jax

        for k in ("a0", *PROPERTY_KEYS7):
            if k not in self.targets:
                raise InputError(f"targets: missing key '{k}' (expected a0, Ec, B, C_prime, C11, C12, C44_0, C44)")
        unknown = [k for k in self.free if k not in FREE_DEFAULT]
        if unknown:
            raise InputError(f"fit.free: unknown parameter(s) {unknown}; allowed: {list(FREE_DEFAULT)}")
        for k, w in self.weights.items():
            if k not in RESIDUAL_KEYS:
                raise InputError(f"fit.weights.{k}: unknown property; allowed: {list(RESIDUAL_KEYS)}")
            if not (w >= 0):
                raise InputError(f"fit.weights.{k}: {w} must be >= 0")
        for k, (lo, hi) in self.bounds.items():
            if not lo < hi:
                raise InputError(f"fit.bounds.{k}: lower {lo} must be below upper {hi}")
            if k in LOG_PARAMS and lo <= 0:
                raise InputError(f"fit.bounds.{k}: lower bound {lo} must be > 0")
        self.degenerate_dropped = []
        free = list(self.free)
        if "beta" in free and "gamma" in free:
            free.remove("gamma")  # E depends on β, γ only through βγ
            self.degenerate_dropped.append("gamma")
        self.variables = tuple(free)
        self.a_star = float(self.targets["a0"])
        self.model = model_for(self.base.cutoff, self.a_star)
        missing = [k for k in RESIDUAL_KEYS if k not in self.weights]
        if missing:
            raise InputError(f"fit.weights: no weight for {missing[0]!r} (one per {list(RESIDUAL_KEYS)})")
        w = np.array([float(self.weights[k]) for k in RESIDUAL_KEYS])
        if w.sum() <= 0:
            raise InputError("fit.weights: at least one weight must be > 0")
        self.w = w
        tv = np.array([self.targets[k] if k != "grad" else 1.0 for k in RESIDUAL_KEYS], float)
        self.tv = tv
        self._base_p = np.asarray(self.base.as_array())
        self._index = [LAMMPS_FIELDS.index(k) for k in self.variables]
        self.value = jax.jit(self._loss)
        self.residuals_jit = jax.jit(self.residuals)
        self.p_of_u_jit = jax.jit(self.p_of_u)  # the parameter map compiled once (op by op it took ~0.1 s a call)
        self.p_of_u_vjp = jax.jit(lambda u, g: jax.vjp(self.p_of_u, u)[1](g)[0])

        def with_aux(u):
            val = self._loss(u)
            return val, val

        fwd = jax.jacfwd(with_aux, has_aux=True)
        self.value_and_grad_fwd = jax.jit(lambda u: fwd(u)[::-1])
        self.value_and_grad_rev = jax.jit(jax.value_and_grad(self._loss))
        self.batch_value_and_grad = jax.jit(jax.vmap(lambda u: fwd(u)[::-1]))
        self.jacobian_jit = jax.jit(jax.jacfwd(self.residuals))  # dr/du: the walks' retraction, the local rank
        # report(): the properties, residuals and loss in one compiled function (three took three compilations)
        # the fixed parameters enter report_jit as an argument, not as constants: the loss of another base (the
        # paper's Table 2 set, scored beside the fit with its own m and γ) is then the same compiled function,
        # loaded from the persistent cache instead of compiled again (8 s of a cold fit's main process)
        report = jax.jit(lambda u, base: (self._properties(u, base), self.residuals(u, base), self._loss(u, base)))
        self.report_jit = lambda u: report(u, self._base_p)

    def compile(self, names, u) -> None:
        """Compile the jitted functions `names` (attributes of this loss) at the shape of `u`, here and into
        JAX's persistent cache: another process's LossFunction of the same spec then loads them instead of
        compiling them again (XLA's compiler already runs on every core, so two processes compiling the
        same function on a 2-core machine cost twice the time: measured, a cold fit 155 s against 102 s
        with one worker)."""
        import jax

        u = np.asarray(u, float)
        for name in names:
            jax.block_until_ready(getattr(self, name)(u))

    # -- parameter mapping -----------------------------------------------------------------
    def p_of_u(self, u, base=None):
        """The 14 LAMMPS-order parameters at optimizer variables u; base: the fixed ones (default this loss's)."""
        import jax.numpy as jnp

        p = jnp.asarray(self._base_p if base is None else base)
        for i, (k, idx) in enumerate(zip(self.variables, self._index)):
            p = p.at[idx].set(from_u(k, u[i]))
        return p

    def u_of_params(self, params: TersoffParams) -> np.ndarray:
        u = np.array([to_u(k, getattr(params, k)) for k in self.variables], float)
        if "gamma" in self.degenerate_dropped:  # carry βγ into β
            iu = self.variables.index("beta")
            u[iu] = np.log(params.beta * params.gamma / self.base.gamma)
        return u

    def params_of_u(self, u) -> TersoffParams:
        p = np.asarray(self.p_of_u_jit(np.asarray(u, float)))
        return dataclasses.replace(self.base, **{k: float(p[LAMMPS_FIELDS.index(k)]) for k in LAMMPS_FIELDS})

    def u_bounds(self, which: dict | None = None) -> list[tuple[float, float]]:
        which = which or self.bounds
        return [(float(to_u(k, which[k][0])), float(to_u(k, which[k][1]))) for k in self.variables]

    # -- the loss --------------------------------------------------------------------------
    def _properties(self, u, base=None):
        return self.model.property_vector(self.p_of_u(u, base), self.a_star)

    def residuals(self, u, base=None):
        """Relative errors (absolute dE/da for 'grad'), in RESIDUAL_KEYS order."""
        import jax.numpy as jnp

        pv = self._properties(u, base)
        vals = jnp.stack([pv[_PV_INDEX[k]] for k in RESIDUAL_KEYS])
        rel = (vals - self.tv) / jnp.abs(self.tv)
        return jnp.where(jnp.arange(len(RESIDUAL_KEYS)) == 1, vals, rel)

    def _loss(self, u, base=None):
        import jax.numpy as jnp

        r = self.residuals(u, base)
        val = jnp.sum(self.w * r * r) / jnp.sum(self.w)
        return jnp.where(jnp.isfinite(val), val, 1.0e6)

    def report(self, u) -> dict:
        """loss, rms_rel_error over the seven properties, and the properties at a*."""
        pv, r, val = (np.asarray(x) for x in self.report_jit(np.asarray(u, float)))
        rel7 = np.array([r[RESIDUAL_KEYS.index(k)] for k in PROPERTY_KEYS7])
        props = {k: float(pv[_PV_INDEX[k]]) for k in PROPERTY_KEYS7}
        props["dE_da"] = float(pv[1])
        return {
            "loss": float(val),
            "rms_rel_error": float(np.sqrt(np.mean(rel7**2))),
            "rel_errors": {k: float(x) for k, x in zip(PROPERTY_KEYS7, rel7)},
            "properties": props,
        }


def structural_degeneracies(params: TersoffParams, names=FREE_DEFAULT, n_configs=24, seed=0, rel_tol=1e-8) -> list:
    """Flat directions of the potential itself: the null space of the Jacobian of the energies of
    `n_configs` random, strained, perturbed 8-atom cells in ln/linear parameters `names`. A direction
    found here cannot be fixed by any data (e.g. ln β + ln γ, since E depends on βγ only)."""
    import jax
    import jax.numpy as jnp

    from msdem.crystal import diamond_cell
    from msdem.tersoff.jax_energy import padded_topology, tersoff_energy
    from msdem.tersoff.kernel import NeighborList

    rng = np.random.default_rng(seed)
    base_p = jnp.asarray(params.as_array())
    idx = [LAMMPS_FIELDS.index(k) for k in names]
    u0 = np.array([to_u(k, getattr(params, k)) for k in names])
    configs = []
    for _ in range(n_configs):
        f = np.eye(3) + 0.05 * rng.uniform(-1, 1, (3, 3))
        pos, cell = diamond_cell(5.43, 1, deformation=f)
        pos = pos + 0.15 * rng.normal(size=pos.shape)
        nl = NeighborList(params.cutoff, 0.0)
        nl.update(pos, cell, (True, True, True))
        configs.append((pos, cell, *padded_topology(nl)))
    # one batch (neighbours padded to the widest cell's): one energy compiled, vmapped, where a stack of
    # n_configs calls compiled n_configs energies (8 s of a cold fit's main process, measured)
    k_max = max(c[2].shape[1] for c in configs)
    wide = [(pos, cell, np.pad(j, ((0, 0), (0, k_max - j.shape[1]))),
             np.pad(sh, ((0, 0), (0, k_max - sh.shape[1]), (0, 0))), np.pad(m, ((0, 0), (0, k_max - m.shape[1]))))
            for pos, cell, j, sh, m in configs]
    batch = tuple(np.stack(arrays) for arrays in zip(*wide))
    energy_batch = jax.vmap(tersoff_energy, in_axes=(None, 0, 0, 0, 0, 0))

    def energies(u):
        p = base_p
        for i, (k, j) in enumerate(zip(names, idx)):
            p = p.at[j].set(from_u(k, u[i]))
        return energy_batch(p, *batch)

    jac = np.asarray(jax.jit(jax.jacfwd(energies))(u0))
    jac = jac / np.linalg.norm(jac, axis=0, keepdims=True).clip(1e-300)  # column scaling
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    flat = []
    for sv, v in zip(s, vt):
        if sv < rel_tol * s[0]:
            v = v / np.max(np.abs(v))
            flat.append({"singular_value": float(sv / s[0]),
                         "direction": {n: round(float(x), 6) for n, x in zip(names, v) if abs(x) > 1e-6}})
    return flat


def local_rank(loss: "LossFunction", u, rel_tol=1e-7) -> dict:
    """Rank of the residual Jacobian in the optimizer variables at u: the exact-fit family has
    dimension len(variables) - rank there."""
    jac = np.asarray(loss.jacobian_jit(np.asarray(u, float)))  # compiled (op by op: minutes)
    s = np.linalg.svd(jac, compute_uv=False)
    rank = int(np.sum(s > rel_tol * s[0]))
    return {"rank": rank, "variables": len(loss.variables), "family_dimension": len(loss.variables) - rank,
            "singular_values": [float(x) for x in s]}
