"""`dem.coupling.mode: shared` (msdem/dem/coupling.py, msdem/dem/response_db.py) against `full` and
against the physics its key relies on.

- the key's premises, measured on the samples themselves: the relaxed stress is a function of the
  strain (a sample relaxed along a 40-step path and one relaxed cold at the end point agree to the
  relaxation tolerance: path independent on the homogeneous branch), and m3̄m maps it,
  S'(P E Pᵀ) = P S'(E) Pᵀ for the canonical frame's signed permutations P;
- `shared` within tol of `full` on a finite-strain path (4 % with 40°) and on one that turns (stretch,
  then lateral contraction) with far fewer relaxations, its stored tangents exact (the samples' own), and
  elements of other orientations reuse one another's states (one relaxation serves all);
- objectivity (a rigid rotation relaxes nothing and gives R σ Rᵀ exactly);
- resume: a law restored from a pickled state_dict continues bit for bit;
- a scene in shared mode, killed and resumed from its last checkpoint, writes the uninterrupted
  run's summary bit for bit (tests/scenes/test_resume_exact.py's check).
"""

import json
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from msdem.crystal import random_rotations
from msdem.dem.coupling import SampleLaw
from msdem.dem.response_db import canonical_frame, lattice_green_lagrange
from msdem.elasticity import from_mandel, mandel
from msdem.sample.factory import make_backend
from msdem.sample.state import SampleSettings
from msdem.tersoff import PAPER_TABLE2

sys.path.insert(0, str(Path(__file__).parent))
from test_coupling_modes import A0_A, CUBIC_GPA, _law, _path, _rot  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _batch(n, fmax, seed=2, **kw):
    st = SampleSettings.from_config(cells=1, fmax_eV_A=fmax, fmax_rel=None, max_steps=20000, **kw)
    return make_backend(PAPER_TABLE2, random_rotations(n, seed), st, device="cpu", a_A=A0_A, seed=0)


@pytest.mark.parametrize("fmax", [1e-4, 1e-7])
def test_relaxed_stress_is_path_independent(fmax):
    """6 random 4 % deformations: relaxed along 40 warm-started steps and in one cold relaxation from
    the perfect lattice. Measured: the stresses differ by 0.4–0.8 × fmax (eV/Å) relative (7.8e-5 at
    1e-4, 4.3e-7 at 1e-6, 5.1e-9 at 1e-8): the difference is the relaxation tolerance, not another
    minimum. A path-dependent state (another minimum) would differ by a finite fraction."""
    rng = np.random.default_rng(5)
    g = 0.04 * rng.normal(size=(6, 3, 3))
    warm, cold = _batch(6, fmax), _batch(6, fmax)
    for t in np.linspace(0, 1, 41)[1:]:
        ow = warm.relax(np.eye(3) + t * g)
    oc = cold.relax(np.eye(3) + g)
    s = np.linalg.norm(ow["stress_GPa"], axis=(1, 2))
    rel = np.linalg.norm(ow["stress_GPa"] - oc["stress_GPa"], axis=(1, 2)) / s
    assert np.max(rel) < 2 * fmax, rel  # fmax in eV/Å read as a relative bound: 2x the largest measured ratio
    assert np.all(ow["converged"]) and np.all(oc["converged"])


def test_canonical_frame_and_cubic_symmetry_of_the_samples():
    """P is a signed permutation with P E Pᵀ canonical (diagonal ascending, xy, xz >= 0); the samples'
    lattice-frame stress obeys S'(P E Pᵀ) = P S'(E) Pᵀ (relaxed to 1e-9 eV/Å, so to ~1e-8 relative)."""
    rng = np.random.default_rng(1)
    e = 0.03 * rng.normal(size=(5, 3, 3))
    e = 0.5 * (e + np.transpose(e, (0, 2, 1)))
    p, ec = canonical_frame(e)
    assert np.allclose(np.abs(p).sum(axis=1), 1) and np.allclose(p @ np.transpose(p, (0, 2, 1)), np.eye(3))
    assert np.allclose(ec, p @ e @ np.transpose(p, (0, 2, 1)), atol=1e-16)
    dg = np.diagonal(ec, axis1=1, axis2=2)
    assert np.all(np.diff(dg, axis=1) >= 0) and np.all(ec[:, 0, 1] >= 0) and np.all(ec[:, 0, 2] >= 0)
    # the samples: unrotated, at U = sqrt(I + 2E) and at the canonical image's U
    batch = _batch(10, 1e-9)
    batch.rotations[:] = np.eye(3)

    def stretch(strain):
        lam, v = np.linalg.eigh(np.eye(3) + 2 * strain)
        return (v * np.sqrt(lam)[:, None, :]) @ np.transpose(v, (0, 2, 1))

    d = np.concatenate([stretch(e), stretch(ec)])
    sig = batch.relax(d)["stress_GPa"]
    j = np.linalg.det(d)[:, None, None]
    dinv = np.linalg.inv(d)
    pk2 = j * dinv @ sig @ np.transpose(dinv, (0, 2, 1))
    assert np.allclose(lattice_green_lagrange(d, np.tile(np.eye(3), (10, 1, 1))), np.concatenate([e, ec]), atol=1e-14)
    expect = p @ pk2[:5] @ np.transpose(p, (0, 2, 1))
    err = np.max(np.abs(pk2[5:] - expect)) / np.max(np.abs(pk2))
    assert err < 1e-7, err
    # and the symmetry is not an identity of any stress: a generic strain's image under P is another state
    assert np.max(np.abs(pk2[5:] - pk2[:5])) > 1e-2 * np.max(np.abs(pk2))


def _run(mode, path, n=4, **kw):
    law = _law(mode, n=n, **kw)
    out = [law.stress(np.broadcast_to(d, (n, 3, 3)).copy()) for _, d, _ in path]
    return law, np.array(out)


@pytest.mark.parametrize("tol", [1e-2, 1e-3])
def test_shared_follows_full(tol):
    """4 elements, random grains, one homogeneous path to 4 % stretch with a 40° rotation (80 steps):
    `shared` within tol of `full` at every step, as its estimate promises (measured 0.53 and 0.51 × tol;
    1.4 and 1.8 × tol with the earlier secant tangents), with at most a third of full's relaxations
    (measured 27 and 94 of 320)."""
    path = list(_path(80, 0.04, 0.7))
    full, s_full = _run("full", path)
    law, s_sh = _run("shared", path, tol=tol)
    err = np.max(np.linalg.norm(s_sh - s_full, axis=(2, 3)) / np.linalg.norm(s_full, axis=(2, 3)))
    assert err <= tol, f"shared off full by {err:.3g} (relative), tol {tol:g}"
    assert law.relaxations < full.relaxations / 3, (law.relaxations, full.relaxations)
    w = law.work_counters()
    assert w["database_states"] == 1 + law.relaxations  # every converged exact relaxation is stored


def test_shared_reuses_states_across_orientations_and_images():
    """6 elements of 6 orientations Q_e deformed so that their lattice-frame strains are one strain and its
    m3̄m images (D_e = Q_e P_eᵀ U P_e Q_eᵀ): one relaxation serves all six, and each gets the stress its
    own sample gives (`full`) to the relaxation tolerance."""
    u = np.eye(3) + np.diag([0.03, -0.01, 0.005]) + 0.004 * (np.ones((3, 3)) - np.eye(3))
    perms = [np.eye(3), np.diag([1.0, -1.0, 1.0]), np.eye(3)[[1, 0, 2]], np.eye(3)[[2, 0, 1]] * [[1], [-1], [1]],
             np.eye(3)[[0, 2, 1]], -np.eye(3)]
    q = random_rotations(6, 9)
    d = np.array([qe @ pe.T @ u @ pe @ qe.T for qe, pe in zip(q, perms)])
    res = {}
    for mode in ("full", "shared"):
        st = SampleSettings.from_config(cells=1, fmax_eV_A=1e-9, fmax_rel=None, max_steps=20000)
        law = SampleLaw(make_backend(PAPER_TABLE2, q, st, device="cpu", a_A=A0_A, seed=0), CUBIC_GPA, mode=mode,
                        tol=1e-3)
        res[mode] = (law, law.stress(d))
    shared, s_sh = res["shared"]
    _, s_full = res["full"]
    assert shared.relaxations == 1, shared.relaxations
    err = np.max(np.abs(s_sh - s_full)) / np.max(np.abs(s_full))
    assert err < 1e-7, err


def test_shared_is_objective():
    """Stretched 3 % in 10 steps, then rigidly rotated through 60°: no relaxation during the rotation and
    R σ Rᵀ to rounding."""
    u = np.eye(3) + np.diag([0.03, -0.01, -0.01]) + 0.005 * (np.ones((3, 3)) - np.eye(3))
    law = _law("shared", tol=1e-3)
    for t in np.linspace(0, 1, 11)[1:]:
        base = law.stress(np.broadcast_to(np.eye(3) + t * (u - np.eye(3)), (4, 3, 3)).copy())
    relaxed = law.relaxations
    for a in np.linspace(0, np.pi / 3, 11)[1:]:
        r = _rot([1.0, 2.0, -0.5], a)
        s = law.stress(np.broadcast_to(r @ u, (4, 3, 3)).copy())
        assert np.max(np.abs(s - r @ base @ r.T)) / np.max(np.abs(base)) < 1e-12
    assert law.relaxations == relaxed


def test_shared_keeps_its_source_across_a_boundary():
    """Two stored states A and B whose first-order predictions disagree by J (|J| = 1e-3 |s|, a stand-in for
    the curvature) and an element moving to and fro by ±1e-6 strain across the midpoint between them: it
    keeps B, the state it was predicted from, while B's estimate holds, so its stress moves by K·ΔE only
    (continuous). The nearest state alone (the rule before) flips between B and A and the stress jumps by
    |J| at each crossing: a damped quasi-static increment near such a boundary did not settle."""
    from msdem.dem.response_db import keys

    law = _law("shared", n=1, tol=1e-2)
    q = law.batch.rotations[:1].copy()
    e1 = np.diag([0.03, -0.01, -0.005]) + 0.002 * (np.ones((3, 3)) - np.eye(3))

    def deformation(t):
        lam, v = np.linalg.eigh(np.eye(3) + 2 * t * e1)
        return q @ ((v * np.sqrt(lam)) @ v.T) @ np.transpose(q, (0, 2, 1))

    x = np.empty((2, 6))
    keys(np.concatenate([deformation(1.0), deformation(1.2)]), np.concatenate([q, q]), x, np.empty((2, 3, 3)))
    db = law.db
    k0 = db.tangent[0].copy()
    s = x @ k0.T
    jump = 1e-3 * np.linalg.norm(s[1]) * np.array([1.0, -1.0, 0.5, 0.0, 0.3, 0.0]) / np.linalg.norm([1, 1, .5, 0, .3, 0])
    s[1] += jump
    db.add(x, s, np.zeros(2), np.stack([k0, k0]), np.zeros(2), np.zeros(2, bool))  # states 1 (A) and 2 (B)
    db.curvature[0] = 1e30  # state 0 never serves here

    def run(nearest_only=False):
        out = []
        for t in (1.1 + 1e-6, 1.1 - 1e-6, 1.1 + 1e-6, 1.1 - 1e-6):
            if nearest_only:  # forget the source: the element takes the nearest canonical state (the rule before)
                law.source[:] = -1
            out.append((law.stress(deformation(t))[0], int(law.source[0])))
        return out

    got = run()
    assert [src for _, src in got] == [2, 2, 2, 2] and law.relaxations == 0, got
    scale = np.linalg.norm(got[0][0])
    steps = [np.linalg.norm(b[0] - a[0]) / scale for a, b in zip(got, got[1:])]
    assert max(steps) < 1e-4, steps  # K·ΔE: 2e-6 strain against 3 % (|J| would be 1e-3)
    # the nearest alone: the source flips at every crossing and the stress jumps by about |J|
    law.d_seen[:] = np.eye(3)  # re-evaluate the same path
    flip = run(nearest_only=True)
    assert [src for _, src in flip] == [2, 1, 2, 1], flip
    jumps = [np.linalg.norm(b[0] - a[0]) / scale for a, b in zip(flip, flip[1:])]
    assert min(jumps) > 5e-4, jumps


def test_shared_keeps_its_frame_across_a_canonical_boundary():
    """An element whose lattice-frame strain has two equal diagonal components moves to and fro across that
    equality by ±1e-6: the canonical key swaps the two axes, so its xy and xz components trade places (a
    jump of √2 × 3e-3 in the key, not a small step). Predicted from one stored state in the frame it was
    first predicted in, the stress moves by K·ΔE only; re-keyed canonically at each step (the rule before)
    the prediction of the same state is made in the other image at each crossing, and the part of the
    state's stress that the cubic linear law does not give (here J, |J| = 1e-2 |s|; in a run, the curvature
    and the secant-updated tangent) enters with y and z swapped: a jump of about 1.4 |J|."""
    from msdem.dem.response_db import keys

    law = _law("shared", n=1, tol=1e-2)
    q = law.batch.rotations[:1].copy()

    def lattice_strain(t):
        return np.array([[0.03, 0.004, 0.001], [0.004, -0.01 + t, 0.0], [0.001, 0.0, -0.01 - t]])

    def deformation(t):
        lam, v = np.linalg.eigh(np.eye(3) + 2 * lattice_strain(t))
        return q @ ((v * np.sqrt(lam)) @ v.T) @ np.transpose(q, (0, 2, 1))

    x = np.empty((1, 6))
    keys(deformation(2e-3), q, x, np.empty((1, 3, 3)))
    db = law.db
    k0 = db.tangent[0].copy()
    s1 = x @ k0.T
    s1 += 1e-2 * np.linalg.norm(s1) * np.array([1.0, -1.0, 0.5, 0.0, 0.3, 0.0]) / np.sqrt(2.34)  # not cubic-linear
    db.add(x, s1, np.zeros(1), k0[None], np.zeros(1), np.zeros(1, bool))  # state 1, on the t > 0 side
    db.curvature[0] = 1e30  # state 0 never serves here

    def run(nearest_only=False):
        out = []
        for t in (1e-6, -1e-6, 1e-6, -1e-6):
            if nearest_only:  # forget the source and its frame: re-keyed canonically (the rule before)
                law.source[:] = -1
            out.append((law.stress(deformation(t))[0], int(law.source[0])))
        return out

    got = run()
    assert [src for _, src in got] == [1, 1, 1, 1] and law.relaxations == 0, got
    scale = np.linalg.norm(got[0][0])
    steps = [np.linalg.norm(b[0] - a[0]) / scale for a, b in zip(got, got[1:])]
    assert max(steps) < 1e-4, steps
    law.d_seen[:] = np.eye(3)
    flip = run(nearest_only=True)
    jumps = [np.linalg.norm(b[0] - a[0]) / scale for a, b in zip(flip, flip[1:])]
    assert min(jumps) > 5e-3, jumps  # measured 1.7e-2


def test_shared_state_resumes_bit_for_bit():
    """Half the finite-strain path, state_dict pickled, a fresh law loads it and goes on: every later stress
    and energy equals the uninterrupted law's exactly, and so do the database's states."""
    path = list(_path(40, 0.04, 0.7))
    a = _law("shared", tol=1e-3)
    ref = [a.stress(np.broadcast_to(d, (4, 3, 3)).copy()) for _, d, _ in path]
    b = _law("shared", tol=1e-3)
    for _, d, _ in path[:20]:
        b.stress(np.broadcast_to(d, (4, 3, 3)).copy())
    saved = pickle.dumps(b.state_dict())
    c = _law("shared", tol=1e-3)
    c.load_state_dict(pickle.loads(saved))
    got = [c.stress(np.broadcast_to(d, (4, 3, 3)).copy()) for _, d, _ in path[20:]]
    assert all(np.array_equal(x, y) for x, y in zip(got, ref[20:]))
    assert np.array_equal(c.energy_density(None), a.energy_density(None))
    assert c.db.n == a.db.n and np.array_equal(c.db.stress[: c.db.n], a.db.stress[: a.db.n])
    assert c.work_counters() == a.work_counters()


def test_shared_scene_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    """tests/scenes/test_resume_exact.py's check in shared mode: a 2x2x2 tension (3 increments of 32 macro
    steps), killed state kept at every 5th step, resumed from the last one: the summary equals the
    uninterrupted run's, every value (msdem regress --exact)."""
    import msdem.scenes.run as run
    from msdem.report.regress import compare_exact

    props = tmp_path / "props.json"
    props.write_text(json.dumps({"a0": A0_A, "C11": CUBIC_GPA[0], "C12": CUBIC_GPA[1], "C44": CUBIC_GPA[2]}))
    scene = {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20], "increments": 1, "deform_steps": 2,
             "stabilize_steps": 30, "max_stabilize_steps": 30, "strain_max": 0.02}
    cfg = {"dem": {"seed": 3, "sample": {"cells": 1, "fmax_eV_A": 1e-6}, "coupling": {"mode": "shared", "tol": 1e-3},
                   "scenes": {"t": scene}}}
    args = (cfg, "t", str(ROOT / "config/potentials/paper_table2.tersoff"), tmp_path / "out")
    with monkeypatch.context() as m:
        m.setattr(run._TimedCheckpointer, "clear", lambda self: None)
        first = run.run_scene(*args, checkpoint_every=5, resume=True, properties=props)
    second = run.run_scene(*args, checkpoint_every=5, resume=True, properties=props)
    assert first["resumed_from_step"] == 0 and second["resumed_from_step"] == 95
    assert 0 < first["relaxations"] and first["database_states"] > 1
    rows, ok = compare_exact(second, first)
    assert ok, rows


def test_compiled_keys_match_the_numpy_frame():
    """The compiled per-element keys (msdem.dem.response_db.keys) are `canonical_frame` of
    `lattice_green_lagrange` (the same arithmetic; the canonical order and signs exactly), and `reframe`
    (a key in a held source's frame, `held_round`) is F·Pᵀ·X·P·Fᵀ."""
    from msdem.dem.response_db import keys

    rng = np.random.default_rng(0)
    d = np.eye(3) + 0.05 * rng.normal(size=(200, 3, 3))
    q = random_rotations(200, 1)
    x, p = np.empty((200, 6)), np.empty((200, 3, 3))
    keys(d, q, x, p)
    p_ref, ec = canonical_frame(lattice_green_lagrange(d, q))
    assert np.array_equal(p, p_ref)
    assert np.max(np.abs(x - mandel(ec))) < 1e-15
    # the key taken into another m3̄m frame F (a held source's): mandel(F Pᵀ X P Fᵀ), F the frame of another strain
    from msdem.dem.response_db import reframe

    f, _ = canonical_frame(lattice_green_lagrange(d[::-1], q))
    xf = np.empty((200, 6))
    reframe(x, p, f, xf)
    expect = mandel(f @ np.transpose(p, (0, 2, 1)) @ from_mandel(x) @ p @ np.transpose(f, (0, 2, 1)))
    assert np.max(np.abs(xf - expect)) < 1e-15
    assert np.max(np.abs(xf - x)) > 1e-3  # another frame is another vector


MPIEXEC = __import__("shutil").which("mpiexec")


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (the mpich wheel provides one)")
def test_two_ranks_share_one_table(tmp_path):
    """A 300 m/s plate shock through a 12x2x2 random polycrystal, serial and on 2 ranks in shared mode: the
    ranks' table is one (rank 0's table holds every converged relaxation of both ranks, plus state 0), and
    the front speed is the serial run's within the tolerance's reach (2 tol). The relaxations of the two
    runs are printed: how much reuse the partition costs or gains."""
    import importlib.util
    import os
    import subprocess

    import yaml

    from msdem.scenes.run import run_scene

    if importlib.util.find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed")
    tol = 3e-3
    config = {**yaml.safe_load((ROOT / "config" / "ci.yaml").read_text())}
    config["dem"] = {"seed": 3, "sample": {"cells": 1, "fmax_eV_A": 1e-6}, "coupling": {"mode": "shared", "tol": tol},
                     "scenes": {"shock": {"kind": "plate", "cells": [12, 2, 2], "size_nm": [120, 20, 20],
                                          "ramp_elements": 4, "velocity_m_s": 300.0}}}
    cfg = tmp_path / "config.yaml"
    cfg.write_text(yaml.safe_dump(config, sort_keys=False))
    potential = str(ROOT / "config/potentials/paper_table2.tersoff")
    serial = run_scene(config, "shock", potential, tmp_path / "serial")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "msdem.cli", "dem", "--config", str(cfg), "--scene", "shock",
           "--potential", potential, "--outdir", str(tmp_path / "mpi"), "--threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    dist = json.loads((tmp_path / "mpi" / "summary.json").read_text())
    assert dist["mpi_ranks"] == 2
    print(f"relaxations: serial {serial['relaxations']}, 2 ranks {dist['relaxations']}; table "
          f"{serial['database_states']} / {dist['database_states']} states")
    for run in (serial, dist):
        assert run["database_states"] == 1 + run["relaxations"] - run["unconverged_relaxations"]
    assert dist["measured_m_s"] == pytest.approx(serial["measured_m_s"], rel=2 * tol)


def test_stored_tangents_are_the_samples_exact_tangents():
    """The database's tangent of a state (msdem.nonlinear.relaxed_tangent_mandel: the 2-atom cell relaxed by
    Newton steps) against central differences of the 8-atom samples' own relaxed S' (FIRE to 1e-10 eV/Å) at
    two random 4 % strains, and the relaxed cubic C at E' = 0: measured 4e-10 and 7e-10 relative (a secant
    tangent, exact along one step only, is off by percents: test_shared_estimate_bounds_the_error_...)."""
    from msdem.nonlinear import relaxed_tangent_mandel

    rng = np.random.default_rng(0)
    e = 0.04 * rng.normal(size=(2, 3, 3))
    e = 0.5 * (e + np.transpose(e, (0, 2, 1)))
    x = mandel(e)
    k, s = relaxed_tangent_mandel(PAPER_TABLE2, A0_A, x)
    batch = _batch(13, 1e-10)
    batch.rotations[:] = np.eye(3)

    def stretch(strain):
        lam, v = np.linalg.eigh(np.eye(3) + 2 * strain)
        return (v * np.sqrt(lam)[:, None, :]) @ np.transpose(v, (0, 2, 1))

    h = 1e-5
    for i in range(2):
        pts = np.array([x[i]] + [x[i] + sgn * h * np.eye(6)[j] for j in range(6) for sgn in (1, -1)])
        d = stretch(from_mandel(pts))
        sig = batch.relax(d)["stress_GPa"] * 1e9
        dinv = np.linalg.inv(d)
        pk2 = mandel(np.linalg.det(d)[:, None, None] * dinv @ sig @ np.transpose(dinv, (0, 2, 1)))
        assert np.max(np.abs(pk2[0] - s[i])) < 1e-9 * np.max(np.abs(s[i]))
        kfd = np.stack([(pk2[1 + 2 * j] - pk2[2 + 2 * j]) / (2 * h) for j in range(6)], axis=1)
        assert np.max(np.abs(kfd - k[i])) < 1e-8 * np.max(np.abs(k[i])), i
    k0 = relaxed_tangent_mandel(PAPER_TABLE2, A0_A, np.zeros(6))[0][0] / 1e9
    assert k0[0, 0] == pytest.approx(CUBIC_GPA[0], rel=1e-8) and k0[0, 1] == pytest.approx(CUBIC_GPA[1], rel=1e-8)
    assert k0[3, 3] == pytest.approx(2 * CUBIC_GPA[2], rel=1e-8)  # Mandel: 2 C44


def test_stored_states_are_the_cell_at_their_canonical_strain():
    """Every stored state of a shared run on random grains (its tangent computed at the element's own lattice-frame
    strain and taken to the canonical frame, R·K·Rᵀ, by `canonical_states`, its stress the 8-atom sample's S' taken
    there) is the 2-atom cell's relaxed S and tangent at the state's canonical strain, to 1e-8 relative: the m3̄m
    map of the tangent is right. A tangent left in the lattice frame misses by O(1)."""
    from msdem.nonlinear import relaxed_tangent_mandel

    law, _ = _run("shared", _turning_path(), n=8, tol=3e-3)
    db = law.db
    assert db.n > 20
    k, s = relaxed_tangent_mandel(PAPER_TABLE2, A0_A, db.strain[1:db.n])
    scale_k = np.max(np.abs(k), axis=(1, 2))[:, None, None]
    assert np.max(np.abs(db.tangent[1:db.n] - k) / scale_k) < 1e-8
    assert np.max(np.abs(db.stress[1:db.n] - s) / np.max(np.abs(s), axis=1)[:, None]) < 1e-8
    strain_lat = mandel(lattice_green_lagrange(np.broadcast_to(_turning_path()[-1][1], (8, 3, 3)),
                                               law.batch.rotations))
    k_lat = relaxed_tangent_mandel(PAPER_TABLE2, A0_A, strain_lat)[0]
    k_can = relaxed_tangent_mandel(PAPER_TABLE2, A0_A, mandel(canonical_frame(from_mandel(strain_lat))[1]))[0]
    assert np.max(np.abs(k_lat - k_can)) > 0.1 * np.max(np.abs(k_can))


def test_compiled_canonical_states_match_the_tensor_rotation():
    """`canonical_states` (compiled) is mandel(P·J·Qᵀ·D⁻¹·σ·D⁻ᵀ·Q·Pᵀ) and the fourth-order rotation of K by P
    (C'_ijkl = P_ia P_jb P_kc P_ld C_abcd), for random D, Q, σ, K and the canonical P of random strains."""
    from msdem.dem.response_db import canonical_states
    from msdem.elasticity import mandel_stiffness, stiffness_from_mandel

    rng = np.random.default_rng(5)
    n = 50
    d = np.eye(3) + 0.05 * rng.normal(size=(n, 3, 3))
    q = random_rotations(n, 2)
    sig = rng.normal(size=(n, 3, 3))
    sig = sig + np.transpose(sig, (0, 2, 1))
    k = rng.normal(size=(n, 6, 6))
    k = k + np.transpose(k, (0, 2, 1))
    p, _ = canonical_frame(lattice_green_lagrange(d, q))
    assert len({tuple(np.rint(m).ravel()) for m in p}) > 5  # several of m3̄m's operations
    s_out, k_out = np.empty((n, 6)), np.empty((n, 6, 6))
    canonical_states(d, q, p, sig, k, s_out, k_out)
    dinv = np.linalg.inv(d)
    pk2 = np.linalg.det(d)[:, None, None] * np.transpose(q, (0, 2, 1)) @ dinv @ sig @ np.transpose(dinv, (0, 2, 1)) @ q
    assert np.max(np.abs(s_out - mandel(p @ pk2 @ np.transpose(p, (0, 2, 1))))) < 1e-13
    expect = mandel_stiffness(np.einsum("sia,sjb,skc,sld,sabcd->sijkl", p, p, p, p, stiffness_from_mandel(k)))
    assert np.max(np.abs(k_out - expect)) < 1e-13


def _turning_path():
    """5 % stretch along x in 40 steps, then at that stretch a lateral contraction to 1.5 % in 40 more, as
    `_path`'s (t, D, U) triples."""
    a = np.outer([1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    ts = np.linspace(0, 1, 41)[1:]
    legs = [np.eye(3) + 0.05 * t * a for t in ts] + [np.eye(3) + 0.05 * a - 0.015 * t * (np.eye(3) - a) for t in ts]
    return [(i, d, d) for i, d in enumerate(legs)]


@pytest.mark.parametrize("tol", [3e-3, 1e-3])
def test_shared_estimate_bounds_the_error_where_the_path_turns(tol):
    """8 random grains along a path that turns (`_turning_path`): every element's stress within tol of full
    (relative to its stress) at every step, as the estimate promises: measured 0.87 and 0.83 × tol, with 103
    and 187 of full's 640 relaxations (12 grains and LAMMPS's Si.tersoff: 0.73 and 0.79 × tol). The earlier
    rule, secant tangents and a curvature halved by a smaller measurement, missed by 5.8 and 12 × tol on the
    turn, with 136 and 246 relaxations."""
    path = _turning_path()
    n = 8
    full, s_full = _run("full", path, n=n)
    law, s_sh = _run("shared", path, n=n, tol=tol)
    err = np.linalg.norm(s_sh - s_full, axis=(2, 3)) / np.linalg.norm(s_full, axis=(2, 3))
    assert np.max(err) <= tol, (np.max(err[:40]) / tol, np.max(err[40:]) / tol)
    assert law.relaxations < full.relaxations / 3, (law.relaxations, full.relaxations)
    old = _law("shared", n=n, tol=tol)
    old.exact_tangents = False
    old.SHARED_CURVATURE_DECAY = 0.5
    s_old = np.array([old.stress(np.broadcast_to(d, (n, 3, 3)).copy()) for _, d, _ in path])
    err_old = np.linalg.norm(s_old - s_full, axis=(2, 3)) / np.linalg.norm(s_full, axis=(2, 3))
    assert np.max(err_old[40:]) > 3 * tol, np.max(err_old[40:]) / tol


def test_exact_start_is_the_samples_minimum():
    """A stored state's relaxation starts at the 2-atom cell's relaxed state of its strain (SampleLaw._exact_start):
    on 8-atom samples at random 4 % strains FIRE takes no step from there at 1e-6 eV/Å (the start's force is below
    1e-8), and the stress is the cold relaxation's (from the perfect lattice, 1e-10 eV/Å) to 2e-8 relative (measured
    1–4e-9), where
    an unrelaxed sample needs a relaxation. The start is refused with perturbations (it would replace them) and of the wrong shape."""
    law = _law("shared", n=6, fmax=1e-6)
    rng = np.random.default_rng(3)
    g = 0.04 * rng.normal(size=(6, 3, 3))
    d = np.eye(3) + g
    idx = np.arange(6)
    start = law._exact_start(d, idx)
    out = law.batch.relax(d, np.ones(6, bool), start)
    assert np.all(out.steps == 0) and np.all(out.converged)
    cold = _batch(6, 1e-10, seed=3).relax(d)
    rel = np.linalg.norm(out.stress_GPa - cold["stress_GPa"], axis=(1, 2)) / np.linalg.norm(cold["stress_GPa"], axis=(1, 2))
    assert np.max(rel) < 2e-8, rel  # the start's force bound 1e-8 read as relative, twice (as the path test)
    stale = _law("shared", n=6, fmax=1e-6).batch.relax(d)
    assert np.all(stale.steps > 10)  # the warm start of an unrelaxed sample at 4 %: FIRE has work to do
    with pytest.raises(ValueError, match="shape"):
        law.batch.relax(d, np.ones(6, bool), start[:3])
    pert = _batch(6, 1e-6, perturb_A=0.01)
    with pytest.raises(ValueError, match="perturb_A"):
        pert.relax(d, np.ones(6, bool), start)
