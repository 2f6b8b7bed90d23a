"""Compiled core of `msdem.nonlinear.elastic_constants_fast` (numba, cached on disk like the kernel's):
the 2-atom cell's ∂W/∂v and ∂W/∂u at a strain and sublattice shift, and the constants from their central
differences along the first-order relaxation path (see that function's docstring)."""

from __future__ import annotations

import numba as nb
import numpy as np

from msdem.tersoff.kernel import det3, efv_core, energy_forces_virial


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


# The kernels below avoid numpy's array expressions (slice assignment from arrays, @, np.linalg): each
# costs numba seconds to compile (its error paths format strings), on every fresh machine, in the fit's
# critical path. Written-out loops and a 3x3 elimination compile in a fraction of that.


_VOIGT_I = (0, 1, 2, 1, 0, 0)
_VOIGT_J = (0, 1, 2, 2, 2, 1)


@nb.njit(cache=True)
def _solve3(a, b, x):
    # x = a⁻¹ b for a 3×3 `a` and b (3, k): Gaussian elimination with partial pivoting (a and b kept)
    m = a.copy()
    k = b.shape[1]
    for i in range(3):
        for j in range(k):
            x[i, j] = b[i, j]
    for c in range(3):
        piv = c
        for r in range(c + 1, 3):
            if abs(m[r, c]) > abs(m[piv, c]):
                piv = r
        if piv != c:
            for j in range(3):
                m[c, j], m[piv, j] = m[piv, j], m[c, j]
            for j in range(k):
                x[c, j], x[piv, j] = x[piv, j], x[c, j]
        for r in range(c + 1, 3):
            factor = m[r, c] / m[c, c]
            for j in range(c, 3):
                m[r, j] -= factor * m[c, j]
            for j in range(k):
                x[r, j] -= factor * x[c, j]
    for c in range(2, -1, -1):
        for j in range(k):
            t = x[c, j]
            for q in range(c + 1, 3):
                t -= m[c, q] * x[q, j]
            x[c, j] = t / m[c, c]


@nb.njit(cache=True)
def _solve_sym3(a, b, x):
    # x = ½(a + aᵀ)⁻¹ b: a finite-difference Hessian symmetrized, then `_solve3`
    sym = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            sym[i, j] = 0.5 * (a[i, j] + a[j, i])
    _solve3(sym, b, x)


@nb.njit(cache=True)
def _pk2_voigt(finv, virial, v0, out_s):
    # S = F⁻¹ τ F⁻ᵀ / v0 (τ the virial) in Voigt order
    for m in range(6):
        i, j = _VOIGT_I[m], _VOIGT_J[m]
        t = 0.0
        for k in range(3):
            for q in range(3):
                t += finv[i, k] * virial[k, q] * finv[j, q]
        out_s[m] = t / v0


@nb.njit(cache=True)
def _site_gradient(f, forces, v0, out):
    # −Fᵀ f₂ / v0: ∂W/∂u of the second site (forces[1]) in the reference frame
    for i in range(3):
        out[i] = -(f[0, i] * forces[1, 0] + f[1, i] * forces[1, 1] + f[2, i] * forces[1, 2]) / v0


@nb.njit(cache=True)
def strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, v, u, out_s, out_du):
    # (∂W/∂v, ∂W/∂u) of the 2-atom cell at Voigt strain v, second site shifted by u: see msdem.nonlinear._strain_state
    f = stretch(v)
    pos = sites.copy()
    for i in range(3):
        pos[1, i] += u[i]
    pos_f, cell_f, finv = np.empty((2, 3)), np.empty((3, 3)), np.empty((3, 3))
    _strained_cell(pos, f, pos_f)
    _strained_cell(cell, f, cell_f)
    forces = np.empty((2, 3))
    virial = np.empty((3, 3))
    energy_forces_virial(pos_f, cell_f, count, nbr_j, nbr_shift, p, forces, virial)
    v0 = a0 ** 3 / 4.0
    _upper_inverse(f, finv)  # f is the upper-triangular stretch
    _pk2_voigt(finv, virial, v0, out_s)
    _site_gradient(f, forces, v0, out_du)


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
            d[k] = -shift_h
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, zero6, d, s2, du2)
            for i in range(3):
                w_uu[i, k] = (du[i] - du2[i]) / (2.0 * shift_h)
        for j in range(6):
            d6 = np.zeros(6)
            d6[j] = shift_h
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, d6, zero3, s, du)
            d6[j] = -shift_h
            strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, d6, zero3, s2, du2)
            for i in range(3):
                w_uv[i, j] = (du[i] - du2[i]) / (2.0 * shift_h)
        _solve_sym3(w_uu, w_uv, gamma)
        for i in range(3):
            for j in range(6):
                gamma[i, j] = -gamma[i, j]

    def g(a, sa, b, sb):  # g(v) = S + Γᵀ ∂W/∂u at v = h (sa e_a + sb e_b) (index -1: none)
        v = np.zeros(6)
        if a >= 0:
            v[a] += sa * h
        if b >= 0:
            v[b] += sb * h
        u = np.zeros(3)
        for i in range(3):
            for j in range(6):
                u[i] += gamma[i, j] * v[j]
        strain_state(p, a0, sites, cell, count, nbr_j, nbr_shift, v, u, s, du)
        out_g = np.empty(6)
        for j in range(6):
            out_g[j] = s[j] + gamma[0, j] * du[0] + gamma[1, j] * du[1] + gamma[2, j] * du[2]
        return out_g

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
    pos, pos_f, cf = np.empty((2, 3)), np.empty((2, 3)), np.empty((3, 3))
    grad, gp, gm = np.empty((3, 1)), np.empty(3), np.empty(3)
    hess, step = np.empty((3, 3)), np.empty((3, 1))
    worst = 0.0
    force = 0.0
    for m in range(strains.shape[0]):
        f = np.eye(3)
        for i in range(3):
            for j in range(3):
                f[i, j] += strains[m] * n[i] * n[j]
        _strained_cell(cell, f, cf)
        u = np.zeros(3)
        for it in range(max_iter + 1):
            for i in range(3):
                pos[0, i] = sites[0, i]
                pos[1, i] = sites[1, i] + u[i]
            _strained_cell(pos, f, pos_f)
            energy_forces_virial(pos_f, cf, count, nbr_j, nbr_shift, p, forces, virial)
            force = max(abs(forces[1, 0]), abs(forces[1, 1]), abs(forces[1, 2]))
            if force < fmax or it == max_iter:
                break
            _site_gradient(f, forces, 1.0, gp)  # ∂E/∂u
            for i in range(3):
                grad[i, 0] = gp[i]
            for k in range(3):
                pos[1, k] = sites[1, k] + u[k] + shift_h
                _strained_cell(pos, f, pos_f)
                energy_forces_virial(pos_f, cf, count, nbr_j, nbr_shift, p, forces, virial)
                _site_gradient(f, forces, 1.0, gp)
                pos[1, k] = sites[1, k] + u[k] - shift_h
                _strained_cell(pos, f, pos_f)
                energy_forces_virial(pos_f, cf, count, nbr_j, nbr_shift, p, forces, virial)
                _site_gradient(f, forces, 1.0, gm)
                pos[1, k] = sites[1, k] + u[k]
                for i in range(3):
                    hess[i, k] = (gp[i] - gm[i]) / (2.0 * shift_h)
            _solve_sym3(hess, grad, step)
            for i in range(3):
                u[i] -= step[i, 0]
        worst = max(worst, force)
        jac = det3(f)
        v0 = a0 ** 3 / 4.0
        sig = 0.0
        for i in range(3):
            for j in range(3):
                sig += n[i] * virial[i, j] * n[j]
        out[m] = sig / (v0 * jac)
    return worst


@nb.njit(cache=True)
def _cell_state(p, sites, u, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, dv, rr, fcv, dfcv, jv,
                cache, out_s, out_du):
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
    efv_core(pos, cf, count, nbr_j, nbr_shift, p, forces, virial, dv, rr, fcv, dfcv, jv, cache)
    for i in range(3):
        forces[1, i] *= 2.0
        for j in range(3):
            virial[i, j] *= 2.0
    _pk2_voigt(finv, virial, v0, out_s)
    _site_gradient(f, forces, v0, out_du)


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
    # cell @ f.T (the rows of `cell`, or of positions (n, 3), deformed by f), into out
    for i in range(cell.shape[0]):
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
    dv, rr, fcv, dfcv = np.empty((kk, 3)), np.empty(kk), np.empty(kk), np.empty(kk)
    jv, cache = np.empty(kk, dtype=np.int64), np.empty((5, kk))
    pos, forces, virial = np.empty((2, 3)), np.empty((2, 3)), np.empty((3, 3))
    s, du, s2, du2 = np.empty(6), np.empty(3), np.empty(6), np.empty(3)
    w_vv, w_uv, w_uu = np.empty((6, 6)), np.empty((3, 6)), np.empty((3, 3))
    count = count.copy()
    count[1] = 0  # the first atom's bonds only (_cell_state: the second site's are their inversion)
    finv, fjinv, cf, cfj = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    v0 = a0 ** 3 / 4.0
    # the zero-strain W_uu, whose inverse starts each relaxation's inverse Hessian (the relaxation moves W_uu by
    # O(strain); BFGS then corrects it from the steps taken, one evaluation a step instead of Newton's seven)
    eye = np.zeros((3, 3))
    for k in range(3):
        eye[k, k] = 1.0
    for k in range(3):
        d = np.zeros(3)
        d[k] = shift_h
        _cell_state(p, sites, d, eye, eye, v0, count, nbr_j, nbr_shift, pos, cell, forces, virial, dv, rr, fcv,
                    dfcv, jv, cache, s2, du2)
        d[k] = -shift_h
        _cell_state(p, sites, d, eye, eye, v0, count, nbr_j, nbr_shift, pos, cell, forces, virial, dv, rr, fcv,
                    dfcv, jv, cache, s, du)
        for i in range(3):
            w_uu[i, k] = (du2[i] - du[i]) / (2.0 * shift_h)
    chord = np.empty((3, 3))
    _solve_sym3(w_uu, eye, chord)
    hinv = np.empty((3, 3))
    step, g_old, y, hy = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    x_uv = np.empty((3, 6))
    for m in range(strains.shape[0]):
        v = strains[m].copy()
        u = np.zeros(3)
        for i in range(3):
            for j in range(6):
                u[i] += gamma[i, j] * v[j]
        f = stretch(v)
        _upper_inverse(f, finv)
        _strained_cell(cell, f, cf)
        for i in range(3):
            for j in range(3):
                hinv[i, j] = chord[i, j]
        force = 0.0
        evals = 0
        for it in range(max_iter + 1):
            _cell_state(p, sites, u, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, dv, rr, fcv,
                        dfcv, jv, cache, s, du)
            evals += 1
            force = max(abs(forces[1, 0]), abs(forces[1, 1]), abs(forces[1, 2]))
            if it > 0:  # BFGS update of the inverse Hessian from the step taken (skipped if not curving up)
                for i in range(3):
                    y[i] = du[i] - g_old[i]
                sy = step[0] * y[0] + step[1] * y[1] + step[2] * y[2]
                if sy > 0.0:
                    for i in range(3):
                        hy[i] = hinv[i, 0] * y[0] + hinv[i, 1] * y[1] + hinv[i, 2] * y[2]
                    yhy = y[0] * hy[0] + y[1] * hy[1] + y[2] * hy[2]
                    for i in range(3):
                        for j in range(3):
                            hinv[i, j] += ((sy + yhy) * step[i] * step[j] / sy - hy[i] * step[j] - step[i] * hy[j]) / sy
            if force < fmax or it == max_iter:
                break
            for i in range(3):
                step[i] = -(hinv[i, 0] * du[0] + hinv[i, 1] * du[1] + hinv[i, 2] * du[2])
                g_old[i] = du[i]
            for i in range(3):
                u[i] += step[i]
        out_force[m] = force
        for i in range(3):
            out_u[m, i] = u[i]
        for i in range(6):
            out_s[m, i] = s[i]
        if want_k:
            for k in range(3):
                d = u.copy()
                d[k] += shift_h
                _cell_state(p, sites, d, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, dv, rr,
                            fcv, dfcv, jv, cache, s2, du2)
                d[k] -= 2.0 * shift_h
                _cell_state(p, sites, d, f, finv, v0, count, nbr_j, nbr_shift, pos, cf, forces, virial, dv, rr,
                            fcv, dfcv, jv, cache, s, du)
                for i in range(3):
                    w_uu[i, k] = (du2[i] - du[i]) / (2.0 * shift_h)
            for j in range(6):
                vj = v.copy()
                vj[j] += h
                fj = stretch(vj)
                _upper_inverse(fj, fjinv)
                _strained_cell(cell, fj, cfj)
                _cell_state(p, sites, u, fj, fjinv, v0, count, nbr_j, nbr_shift, pos, cfj, forces, virial, dv, rr,
                            fcv, dfcv, jv, cache, s2, du2)
                vj[j] -= 2.0 * h
                fj = stretch(vj)
                _upper_inverse(fj, fjinv)
                _strained_cell(cell, fj, cfj)
                _cell_state(p, sites, u, fj, fjinv, v0, count, nbr_j, nbr_shift, pos, cfj, forces, virial, dv, rr,
                            fcv, dfcv, jv, cache, s, du)
                for i in range(6):
                    w_vv[i, j] = (s2[i] - s[i]) / (2.0 * h)
                for i in range(3):
                    w_uv[i, j] = (du2[i] - du[i]) / (2.0 * h)
            evals += 18
            _solve_sym3(w_uu, w_uv, x_uv)  # W_uu⁻¹ W_uv
            for i in range(6):
                for j in range(6):
                    t = 0.5 * (w_vv[i, j] + w_vv[j, i])
                    for q in range(3):
                        t -= w_uv[q, i] * x_uv[q, j]
                    out_k[m, i, j] = t
        out_evals[m] = evals
