"""Compiled core of `msdem.nonlinear.elastic_constants_fast` (numba, cached on disk like the kernel's):
the 2-atom cell's ∂W/∂v and ∂W/∂u at a strain and sublattice shift, and the constants from their central
differences along the first-order relaxation path (see that function's docstring)."""

from __future__ import annotations

import numba as nb
import numpy as np

from msdem.tersoff.kernel import efv_core, energy_forces_virial


@nb.njit(cache=True)
def stretch(v):
    # stretch_of_strain(strain_tensor(v)) written out (the same upper-triangular Cholesky factor)
    c00, c11, c22 = 1.0 + 2.0 * v[0], 1.0 + 2.0 * v[1], 1.0 + 2.0 * v[2]
    c01, c02, c12 = v[5], v[4], v[3]
    f = np.zeros((3, 3))
    f[0, 0] = np.sqrt(c00)
    f[0, 1] = c01 / f[0, 0]
    f[0, 2] = c02 / f[0, 0]
    f[1, 1] = np.sqrt(c11 - f[0, 1] * f[0, 1])
    f[1, 2] = (c12 - f[0, 1] * f[0, 2]) / f[1, 1]
    f[2, 2] = np.sqrt(c22 - f[0, 2] * f[0, 2] - f[1, 2] * f[1, 2])
    return f


@nb.njit(cache=True)
def strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, v, u, out_s, out_du):
    # (∂W/∂v, ∂W/∂u) of the 2-atom cell at Voigt strain v, second site shifted by u: see msdem.nonlinear._strain_state
    f = stretch(v)
    pos = sites.copy()
    pos[1, :] += u
    forces = np.empty((2, 3))
    virial = np.empty((3, 3))
    energy_forces_virial(pos @ f.T, cell @ f.T, count, nbr_j, nbr_shift, p, forces, virial)
    v0 = a0 ** 3 / 4.0
    finv = np.linalg.inv(f)
    s = finv @ virial @ finv.T / v0
    out_s[0], out_s[1], out_s[2] = s[0, 0], s[1, 1], s[2, 2]
    out_s[3], out_s[4], out_s[5] = s[1, 2], s[0, 2], s[0, 1]
    out_du[:] = -(f.T @ forces[1]) / v0


@nb.njit(cache=True)
def constants(p, a0, sites, cell, count, nbr_j, nbr_shift, h, shift_h, relaxed):
    # [C11, C12, C44, C111, C112, C123, C144, C155, C456] (eV/Å³) as elastic_constants_fast documents
    s, du, s2, du2 = np.empty(6), np.empty(3), np.empty(6), np.empty(3)
    gamma = np.zeros((3, 6))
    zero3, zero6 = np.zeros(3), np.zeros(6)
    if relaxed:
        w_uu, w_uv = np.empty((3, 3)), np.empty((3, 6))
        for k in range(3):
            d = np.zeros(3)
            d[k] = shift_h
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, zero6, d, s, du)
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, zero6, -d, s2, du2)
            w_uu[:, k] = (du - du2) / (2.0 * shift_h)
        for j in range(6):
            d6 = np.zeros(6)
            d6[j] = shift_h
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, d6, zero3, s, du)
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, -d6, zero3, s2, du2)
            w_uv[:, j] = (du - du2) / (2.0 * shift_h)
        gamma = np.ascontiguousarray(-np.linalg.solve(0.5 * (w_uu + w_uu.T), w_uv))
    gamma_t = np.ascontiguousarray(gamma.T)

    def g(a, sa, b, sb):  # g(v) = S + Γᵀ ∂W/∂u at v = h (sa e_a + sb e_b) (index -1: none)
        v = np.zeros(6)
        if a >= 0:
            v[a] += sa * h
        if b >= 0:
            v[b] += sb * h
        strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, v, gamma @ v, s, du)
        return s + gamma_t @ du

    g0 = g(-1, 0.0, -1, 0.0)
    p1, m1 = g(0, 1.0, -1, 0.0), g(0, -1.0, -1, 0.0)
    p4, m4 = g(3, 1.0, -1, 0.0), g(3, -1.0, -1, 0.0)
    p5, m5 = g(4, 1.0, -1, 0.0), g(4, -1.0, -1, 0.0)
    hh = h * h
    out = np.empty(9)
    out[0] = (p1[0] - m1[0]) / (2.0 * h)
    out[1] = (p1[1] - m1[1]) / (2.0 * h)
    out[2] = (p4[3] - m4[3]) / (2.0 * h)
    out[3] = (p1[0] - 2.0 * g0[0] + m1[0]) / hh
    out[4] = (p1[1] - 2.0 * g0[1] + m1[1]) / hh
    out[6] = (p4[0] - 2.0 * g0[0] + m4[0]) / hh
    out[7] = (p5[0] - 2.0 * g0[0] + m5[0]) / hh
    # mixed second differences: C123 = ∂²g1/∂v2∂v3, C456 = ∂²g4/∂v5∂v6
    out[5] = (g(1, 1.0, 2, 1.0)[0] - g(1, 1.0, 2, -1.0)[0] - g(1, -1.0, 2, 1.0)[0]
              + g(1, -1.0, 2, -1.0)[0]) / (4.0 * hh)
    out[8] = (g(4, 1.0, 5, 1.0)[3] - g(4, 1.0, 5, -1.0)[3] - g(4, -1.0, 5, 1.0)[3]
              + g(4, -1.0, 5, -1.0)[3]) / (4.0 * hh)
    return out


@nb.njit(cache=True)
def uniaxial_curve(p, a0, sites, cell, count, nbr_j, nbr_shift, n, strains, shift_h, fmax, max_iter, out):
    # σ_nn (eV/Å³) of F = I + ε n⊗n for each ε of `strains`, the second site's shift u relaxed by Newton
    # steps on ∂E/∂u with its Hessian from central differences (step shift_h Å) until |force| < fmax
    # (eV/Å); returns the largest remaining force. See msdem.nonlinear.uniaxial_strain_stress_fast.
    forces = np.empty((2, 3))
    virial = np.empty((3, 3))
    worst = 0.0
    for m in range(strains.shape[0]):
        f = np.eye(3)
        for i in range(3):
            for j in range(3):
                f[i, j] += strains[m] * n[i] * n[j]
        cf = cell @ f.T
        u = np.zeros(3)
        grad = np.empty(3)
        hess = np.empty((3, 3))
        for it in range(max_iter + 1):
            pos = sites.copy()
            pos[1, :] += u
            energy_forces_virial(pos @ f.T, cf, count, nbr_j, nbr_shift, p, forces, virial)
            force = np.max(np.abs(forces[1]))
            if force < fmax or it == max_iter:
                break
            grad[:] = -(f.T @ forces[1])  # ∂E/∂u
            for k in range(3):
                pk = sites.copy()
                pk[1, :] += u
                pk[1, k] += shift_h
                energy_forces_virial(pk @ f.T, cf, count, nbr_j, nbr_shift, p, forces, virial)
                gp = -(f.T @ forces[1])
                pk[1, k] -= 2.0 * shift_h
                energy_forces_virial(pk @ f.T, cf, count, nbr_j, nbr_shift, p, forces, virial)
                hess[:, k] = (gp + f.T @ forces[1]) / (2.0 * shift_h)
            u -= np.linalg.solve(0.5 * (hess + hess.T), grad)
        worst = max(worst, force)
        jac = np.linalg.det(f)
        v0 = a0 ** 3 / 4.0
        sig = 0.0
        for i in range(3):
            for j in range(3):
                sig += n[i] * virial[i, j] * n[j]
        out[m] = sig / (v0 * jac)
    return worst


@nb.njit(cache=True)
def _cell_state(p, sites, u, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, scratch, iscratch,
                out_s, out_du):
    # (∂W/∂v (6,), ∂W/∂u (3,)) at stretch f (its inverse finv, the strained cell cf) with the second site
    # shifted by u: strain_state with the stretch and every buffer the caller's (2-atom cell, no allocation).
    # `count` holds the first atom's bonds only (count[1] = 0): a 2-atom cell of one species is centrosymmetric
    # about the midpoint of its two sites for every F and u (the inversion swaps the sublattices), so the second
    # site energy equals the first, E = 2 E_1(r), r the offset of the second sublattice: the virial and the
    # second site's force are twice those of the first atom's bonds, at half the cost
    for a in range(2):
        for i in range(3):
            x = sites[a, 0] * f[i, 0] + sites[a, 1] * f[i, 1] + sites[a, 2] * f[i, 2]
            if a == 1:
                x += u[0] * f[i, 0] + u[1] * f[i, 1] + u[2] * f[i, 2]
            pos[a, i] = x
    efv_core(pos, cf, count, nbr_j, nbr_shift, p, forces, virial, scratch[0:3].T, scratch[3], scratch[4], scratch[5],
             iscratch, scratch[6:11])
    for i in range(3):
        forces[1, i] *= 2.0
        for j in range(3):
            virial[i, j] *= 2.0
    s = finv @ virial @ finv.T
    out_s[0], out_s[1], out_s[2] = s[0, 0] / v0, s[1, 1] / v0, s[2, 2] / v0
    out_s[3], out_s[4], out_s[5] = s[1, 2] / v0, s[0, 2] / v0, s[0, 1] / v0
    for i in range(3):
        out_du[i] = -(f[0, i] * forces[1, 0] + f[1, i] * forces[1, 1] + f[2, i] * forces[1, 2]) / v0


@nb.njit(cache=True)
def _upper_inverse(f, out):
    # the inverse of an upper-triangular 3 x 3 matrix (a `stretch`), into out
    out[:, :] = 0.0
    out[0, 0], out[1, 1], out[2, 2] = 1.0 / f[0, 0], 1.0 / f[1, 1], 1.0 / f[2, 2]
    out[0, 1] = -f[0, 1] * out[1, 1] * out[0, 0]
    out[1, 2] = -f[1, 2] * out[2, 2] * out[1, 1]
    out[0, 2] = -(f[0, 1] * out[1, 2] + f[0, 2] * out[2, 2]) * out[0, 0]


@nb.njit(cache=True)
def _strained_cell(cell, f, out):
    # cell @ f.T (the rows of `cell` deformed by f), into out
    for i in range(3):
        for j in range(3):
            out[i, j] = cell[i, 0] * f[j, 0] + cell[i, 1] * f[j, 1] + cell[i, 2] * f[j, 2]


@nb.njit(cache=True)
def relaxed_tangents(p, a0, sites, cell, count, nbr_j, nbr_shift, strains, gamma, h, shift_h, fmax, max_iter,
                     want_k, out_k, out_s, out_u, out_force, out_evals):
    # for each Voigt strain v of `strains` (k, 6): the sublattice shift relaxed (quasi-Newton steps from u = Γ v,
    # Γ (3, 6) the first-order relaxation path at zero strain, their inverse Hessian the zero-strain W_uu⁻¹ (by
    # central differences of step shift_h Å) updated by BFGS at each step, until the second site's force is below
    # fmax eV/Å), the relaxed second Piola–Kirchhoff stress S (eV/Å³, Voigt) and the relaxed tangent
    # dS/dv = W_vv − W_vu W_uu⁻¹ W_uv (central differences of the exact ∂W/∂v and ∂W/∂u, step h in strain; only
    # with want_k); the relaxed shift u (Å, reference frame), the force left (eV/Å) and the cell evaluations
    # used. See msdem.nonlinear.relaxed_tangent_mandel.
    kk = nbr_j.shape[1]
    scratch = np.empty((11, kk))
    iscratch = np.empty(kk, dtype=np.int64)
    pos, forces, virial = np.empty((2, 3)), np.empty((2, 3)), np.empty((3, 3))
    s, du, s2, du2 = np.empty(6), np.empty(3), np.empty(6), np.empty(3)
    w_vv, w_uv, w_uu = np.empty((6, 6)), np.empty((3, 6)), np.empty((3, 3))
    count = count.copy()
    count[1] = 0  # the first atom's bonds only (_cell_state: the second site's are their inversion)
    finv, fjinv, cf, cfj = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    v0 = a0 ** 3 / 4.0
    # the zero-strain W_uu, whose inverse starts each relaxation's inverse Hessian (the relaxation moves W_uu by
    # O(strain); BFGS then corrects it from the steps taken, one evaluation a step instead of Newton's seven)
    eye = np.eye(3)
    zero3 = np.zeros(3)
    for k in range(3):
        d = zero3.copy()
        d[k] = shift_h
        _cell_state(p, sites, d, eye, eye, v0, count, nbr_j, nbr_shift, pos, cell, forces, virial, scratch, iscratch,
                    s2, du2)
        d[k] = -shift_h
        _cell_state(p, sites, d, eye, eye, v0, count, nbr_j, nbr_shift, pos, cell, forces, virial, scratch, iscratch,
                    s, du)
        w_uu[:, k] = (du2 - du) / (2.0 * shift_h)
    chord = np.linalg.inv(0.5 * (w_uu + w_uu.T))
    hinv = np.empty((3, 3))
    step, g_old, y = np.empty(3), np.empty(3), np.empty(3)
    for m in range(strains.shape[0]):
        v = strains[m].copy()
        u = gamma @ v
        f = stretch(v)
        _upper_inverse(f, finv)
        _strained_cell(cell, f, cf)
        hinv[:, :] = chord
        force = 0.0
        evals = 0
        for it in range(max_iter + 1):
            _cell_state(p, sites, u, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, scratch, iscratch,
                        s, du)
            evals += 1
            force = max(abs(forces[1, 0]), abs(forces[1, 1]), abs(forces[1, 2]))
            if it > 0:  # BFGS update of the inverse Hessian from the step taken (skipped if not curving up)
                for i in range(3):
                    y[i] = du[i] - g_old[i]
                sy = step[0] * y[0] + step[1] * y[1] + step[2] * y[2]
                if sy > 0.0:
                    hy = hinv @ y
                    yhy = y[0] * hy[0] + y[1] * hy[1] + y[2] * hy[2]
                    for i in range(3):
                        for j in range(3):
                            hinv[i, j] += ((sy + yhy) * step[i] * step[j] / sy - hy[i] * step[j] - step[i] * hy[j]) / sy
            if force < fmax or it == max_iter:
                break
            for i in range(3):
                step[i] = -(hinv[i, 0] * du[0] + hinv[i, 1] * du[1] + hinv[i, 2] * du[2])
                g_old[i] = du[i]
            u += step
        out_force[m] = force
        out_u[m] = u
        out_s[m] = s
        if want_k:
            for k in range(3):
                d = u.copy()
                d[k] += shift_h
                _cell_state(p, sites, d, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, scratch,
                            iscratch, s2, du2)
                d[k] -= 2.0 * shift_h
                _cell_state(p, sites, d, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, scratch,
                            iscratch, s, du)
                w_uu[:, k] = (du2 - du) / (2.0 * shift_h)
            for j in range(6):
                vj = v.copy()
                vj[j] += h
                fj = stretch(vj)
                _upper_inverse(fj, fjinv)
                _strained_cell(cell, fj, cfj)
                _cell_state(p, sites, u, fj, fjinv, v0, count, nbr_j, nbr_shift, pos, cfj, forces, virial, scratch,
                            iscratch, s2, du2)
                vj[j] -= 2.0 * h
                fj = stretch(vj)
                _upper_inverse(fj, fjinv)
                _strained_cell(cell, fj, cfj)
                _cell_state(p, sites, u, fj, fjinv, v0, count, nbr_j, nbr_shift, pos, cfj, forces, virial, scratch,
                            iscratch, s, du)
                w_vv[:, j] = (s2 - s) / (2.0 * h)
                w_uv[:, j] = (du2 - du) / (2.0 * h)
            evals += 18
            w_uu = 0.5 * (w_uu + w_uu.T)
            out_k[m] = 0.5 * (w_vv + w_vv.T) - w_uv.T @ np.linalg.solve(w_uu, w_uv)
        out_evals[m] = evals
