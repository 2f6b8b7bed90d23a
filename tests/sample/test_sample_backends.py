"""Conformance of the atomic-sample back ends: one suite run on the CPU `SampleBatch` and on the CUDA
`CudaSampleBatch` (numba's CUDA simulator), and a tiny DEM scene through `msdem dem-scene` with
`dem.backend: cuda`, killed at a checkpoint and resumed, against the CPU scene.

The simulator (NUMBA_ENABLE_CUDASIM=1) must be on before numba is imported, so the suite runs in a
child process (this file run as a script) that holds both back ends; the tests here read its JSON.
Each case runs the same code on both back ends and checks the interface's promises on each
(`SUITE`); the CPU results are the reference for the CUDA ones (`CROSS`). The CPU path's stresses
are checked against LAMMPS in test_sample.py.

Tolerances: the CPU path is deterministic, so its round trips are exact (0); CUDA sums over atoms in
another order (tree reductions, atomic adds, whose order the simulator's thread scheduling may
change between runs), so CUDA against CPU and CUDA round trips agree to rounding, amplified over at
most a few dozen FIRE steps: 1e-9 relative (observed ~1e-13). Relaxations are capped at a few
FIRE steps (the simulator runs each thread as Python, ~0.1 s per 8-atom sample-step): the
results then depend on the warm start, which is what the save/restore and round-trip cases need.
"""

import json
import os
import pickle
import re
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
POTENTIAL = ROOT / "config/potentials/paper_table2.tersoff"
REL = 1e-9  # CUDA vs CPU, and CUDA round trips: rounding (see the module docstring)
A_A = 5.432  # any lattice constant: both back ends get the same
CUBIC_GPA = (142.5, 75.6, 69.0)  # C11, C12, C44: only the law's wave speed uses them
cuda = None  # numba.cuda in the child
SWITCH_INTERVAL_S = 1e-4  # the simulator runs one Python thread per CUDA thread; 5 ms GIL slices idle it
CASES = ("interface", "relax", "save_restore", "checkpoint", "checkpoint_enlarged", "law_adaptive", "law_tangent",
         "law_shared", "predict")


def rel_diff(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    return float(np.max(np.abs(a - b))) / scale


# ---- the suite: run on one back end class, in the child --------------------------------------------------
def _inputs(n):
    from msdem.crystal import random_rotation

    rng = np.random.default_rng(11)
    rots = np.array([random_rotation(rng) for _ in range(n)])
    d = [np.eye(3) + 0.01 * rng.uniform(-1, 1, size=(n, 3, 3)) for _ in range(3)]
    return rots, d


def _make(cls, n=2, max_steps=12, **kw):
    """A back end of class `cls` built as msdem.sample.factory.make_backend builds it (the strain
    response handed in), so that one suite runs each class directly."""
    from msdem.sample.factory import strain_response
    from msdem.sample.state import SampleSettings
    from msdem.tersoff import PAPER_TABLE2

    rots, _ = _inputs(n)
    settings = SampleSettings.from_config(**{"cells": 1, "fmax_eV_A": 1e-6, "max_steps": max_steps, **kw})
    response = strain_response(PAPER_TABLE2, 1, A_A) if settings.needs_response else None
    return cls(PAPER_TABLE2, rots, settings, a_A=A_A, seed=0, sample_ids=None, response=response)


def _positions_A(batch, saved, d):
    """Cartesian positions (S, N, 3) Å of fractional positions `saved` in the cells of `d`."""
    return np.einsum("sij,sjk->sik", saved, batch.cells(d))


def _same(a, b, exact: bool, what: str) -> float:
    """a and b agree exactly (CPU) or to REL (CUDA); returns the relative difference."""
    r = rel_diff(a, b)
    assert (r == 0.0) if exact else (r < REL), f"{what}: relative difference {r:.3g}"
    return r


def case_interface(cls, exact):
    from msdem.sample.backend import FLAG_ARRAYS, PREDICTOR_ARRAYS, STATE_ARRAYS, SampleBackend

    b = _make(cls, n=3)
    assert isinstance(b, SampleBackend)
    assert (b.n_samples, b.n_atoms, b.k, b.total_steps) == (3, 8, 16, 0)
    assert b.mass_amu == pytest.approx(8 * 28.0855, rel=1e-12)
    assert b.reference_volume_A3() == pytest.approx(A_A ** 3, rel=1e-12)
    rots, (d, _, _) = _inputs(3)
    cells = b.cells(d)
    assert np.allclose(cells[1], (d[1] @ rots[1] @ (A_A * np.eye(3))).T, rtol=0, atol=1e-12)
    bad = d.copy()
    bad[2] = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="sample 2: deformation gradient has det"):
        b.relax(bad)
    with pytest.raises(ValueError, match="2 deformation gradients for 3 samples"):
        b.relax(d[:2])
    assert set(b.state_dict()) == {*STATE_ARRAYS, *PREDICTOR_ARRAYS, *FLAG_ARRAYS, "k", "total_steps"}
    assert b.save_positions().shape == (3, 8, 3)
    return {"cells": cells.tolist()}


def case_relax(cls, exact):
    from msdem.sample.backend import RESULT_KEYS

    b = _make(cls, n=3)
    _, (d1, d2, _) = _inputs(3)
    out = b.relax(d1)
    assert set(RESULT_KEYS) <= set(out), sorted(out)
    assert out["stress_GPa"].shape == (3, 3, 3) and out["energy_eV_per_atom"].shape == (3,)
    assert np.all(out["steps"] == 12) and not out["converged"].any()  # capped: the warm start matters later
    assert np.all(out["neighbor_builds"] == 1) and b.total_steps == 36
    assert np.allclose(out["stress_GPa"], np.transpose(out["stress_GPa"], (0, 2, 1)), rtol=0, atol=1e-12)
    pos1 = b.save_positions()
    active = np.array([True, False, True])
    out2 = b.relax(d2, active)
    pos2 = b.save_positions()
    assert np.array_equal(pos2[1], pos1[1]), "an inactive sample moved"
    assert np.all(out2["stress_GPa"][1] == 0) and out2["steps"][1] == 0 and out2["energy_eV_per_atom"][1] == 0
    assert not np.array_equal(pos2[0], pos1[0])
    assert b.total_steps == 36 + int(out2["steps"].sum()) and out2["active"].tolist() == active.tolist()
    return {"stress_GPa": out["stress_GPa"].tolist(), "energy_eV_per_atom": out["energy_eV_per_atom"].tolist(),
            "max_force_eV_per_A": out["max_force_eV_per_A"].tolist(),
            "positions_A": _positions_A(b, pos1, d1).tolist(), "stress2_GPa": out2["stress_GPa"].tolist(),
            "positions2_A": _positions_A(b, pos2, d2).tolist(), "steps": out["steps"].tolist(),
            "steps2": out2["steps"].tolist()}


def case_save_restore(cls, exact):
    _, (d1, d2, d3) = _inputs(2)
    small = d1 + 0.2 * (d2 - d1)  # within the skin: no neighbour rebuild, the topology stays that of d1
    b = _make(cls)
    b.relax(d1)
    saved = b.save_positions()
    warm = b.save_warm_start()
    assert np.all(b.relax(small)["neighbor_builds"] == 0)
    assert not np.array_equal(b.save_positions(), saved)
    b.restore_positions(saved)
    assert np.array_equal(b.save_positions(), saved), "restore_positions did not restore"
    with pytest.raises(ValueError, match="shape"):
        b.restore_positions(saved[:1])
    # the positions alone keep the strain of `small` as the prediction's start: the whole warm start goes back
    assert not np.array_equal(b.strain_ref, warm["strain_ref"])
    b.restore_warm_start(warm)
    out = b.relax(d3)
    twin = _make(cls)
    twin.relax(d1)
    ref = twin.relax(d3)
    r = _same(out["stress_GPa"], ref["stress_GPa"], exact, "stress after restore vs never moved")
    _same(b.save_positions(), twin.save_positions(), exact, "positions after restore vs never moved")
    # without the restore the d3 relaxation starts elsewhere and ends elsewhere (the test can fail)
    other = _make(cls)
    other.relax(d1)
    other.relax(small)
    moved = rel_diff(other.relax(d3)["stress_GPa"], ref["stress_GPa"])
    assert moved > 1e3 * REL, moved
    return {"restored_vs_twin": r, "unrestored_vs_twin": moved, "stress_GPa": out["stress_GPa"].tolist()}


def case_checkpoint(cls, exact):
    _, (d1, d2, _) = _inputs(2)
    b = _make(cls)
    b.relax(d1)
    state = pickle.loads(pickle.dumps(b.state_dict()))
    fresh = _make(cls)
    fresh.load_state_dict(state)
    again = fresh.state_dict()
    for key, value in state.items():
        assert np.array_equal(again[key], value), f"state {key!r} changed in the round trip"
    out, out_f = b.relax(d2), fresh.relax(d2)
    r = _same(out_f["stress_GPa"], out["stress_GPa"], exact, "stress after load_state_dict")
    _same(fresh.save_positions(), b.save_positions(), exact, "positions after load_state_dict")
    assert out_f["steps"].tolist() == out["steps"].tolist() and fresh.total_steps == b.total_steps
    assert np.array_equal(out_f["neighbor_builds"], out["neighbor_builds"])
    cold = _make(cls).relax(d2)["stress_GPa"]  # what a load that did nothing would give
    assert rel_diff(cold, out["stress_GPa"]) > 1e3 * REL
    with pytest.raises(ValueError, match="shape"):
        _make(cls, n=3).load_state_dict(state)
    return {"loaded_vs_original": r, "stress_GPa": out["stress_GPa"].tolist(), "state": {
        k: np.asarray(v).tolist() for k, v in state.items()}}


def case_checkpoint_enlarged(cls, exact):
    """A state whose neighbour arrays were enlarged (strong compression: more than 16 neighbours)."""
    _, (d1, _, _) = _inputs(1)
    b = _make(cls, n=1, max_steps=3)
    b.relax(0.75 * d1)
    assert b.k == 32
    fresh = _make(cls, n=1, max_steps=3)
    fresh.load_state_dict(b.state_dict())
    assert fresh.k == 32
    out, out_f = b.relax(0.76 * d1), fresh.relax(0.76 * d1)
    r = _same(out_f["stress_GPa"], out["stress_GPa"], exact, "stress after loading an enlarged state")
    assert out["neighbor_builds"][0] == 0  # the loaded topology was used, not rebuilt
    return {"loaded_vs_original": r, "stress_GPa": out["stress_GPa"].tolist()}


def _law(cls, mode):
    from msdem.dem.coupling import SampleLaw

    return SampleLaw(_make(cls, max_steps=6), CUBIC_GPA, mode=mode, tol=1e-4)


def case_law_adaptive(cls, exact):
    from msdem.dem.law import MaterialLaw

    law = _law(cls, "adaptive")
    assert isinstance(law, MaterialLaw) and law.n_elements == 2
    rng = np.random.default_rng(5)
    sym = rng.uniform(-1, 1, size=(2, 3, 3))
    sym = 0.5 * (sym + np.transpose(sym, (0, 2, 1)))
    d = np.eye(3) + np.array([1e-3, 3e-5])[:, None, None] * sym  # element 0 relaxes, 1 uses its tangent
    last = law.last_stress.copy()
    s1 = law.stress(d)
    assert law.relaxations == 1 and law.last_d[1].tolist() == np.eye(3).tolist()
    expect1 = last[1] + np.einsum("ijkl,kl->ij", law.tangent[1], d[1] - np.eye(3))
    assert np.allclose(s1[1], expect1, rtol=1e-12, atol=0)
    state = pickle.loads(pickle.dumps(law.state_dict()))
    fresh = _law(cls, "adaptive")
    fresh.load_state_dict(state)
    d2 = d + 2e-3 * sym[::-1]
    s2, s2_f = law.stress(d2), fresh.stress(d2)
    r = _same(s2_f, s2, exact, "adaptive law: stress after load_state_dict")
    assert fresh.relaxations == law.relaxations == 3
    e, e_f = law.energy_density(d2), fresh.energy_density(d2)
    _same(e_f, e, exact, "adaptive law: energy density after load_state_dict")
    return {"tangent_Pa": law.tangent.tolist(), "stress_Pa": s1.tolist(), "stress2_Pa": s2.tolist(),
            "energy_J_m3": e.tolist(), "loaded_vs_original": r, "e0": law.e0.tolist()}


def case_law_tangent(cls, exact):
    from msdem.crystal import diamond_fractional

    law = _law(cls, "tangent")
    steps = law.batch.total_steps
    rng = np.random.default_rng(6)
    d = np.eye(3) + 1e-3 * rng.uniform(-1, 1, size=(2, 3, 3))
    s = law.stress(d)
    eps = 0.5 * (d + np.transpose(d, (0, 2, 1))) - np.eye(3)
    assert np.allclose(s, np.einsum("eijkl,ekl->eij", law.tangent, eps), rtol=1e-12, atol=0)
    assert law.batch.total_steps == steps and law.relaxations == 0  # no relaxation in tangent mode
    e = law.energy_density(d)
    assert np.all(e > 0)
    # the tangent relaxations restore the samples' positions after each strain (on the device too), so
    # the reference relaxation at D = I starts from the perfect lattice (zero forces) and stays there
    frac = law.batch.save_positions()
    off = float(np.max(np.abs(frac - diamond_fractional(1))))
    assert off < 1e-12, f"positions not restored after the tangent relaxations: {off:.3g} off the lattice"
    return {"tangent_Pa": law.tangent.tolist(), "stress_Pa": s.tolist(), "energy_J_m3": e.tolist(),
            "positions_after": frac.tolist()}


def case_law_shared(cls, exact):
    """`dem.coupling.mode: shared` on the back end (issue 34): its relaxations store states, a small step is
    served from the table, a step past its estimate is relaxed and stored, and a law resumed from the
    pickled state gives the same stresses, energies and table. Only converged relaxations are stored, so
    the tolerance is one the simulator reaches in a few FIRE steps (1e-2 eV/Å: 15-16 steps at 2 % strain)."""
    from msdem.dem.coupling import SampleLaw

    def law():
        return SampleLaw(_make(cls, max_steps=20, fmax_eV_A=1e-2, fmax_rel=None), CUBIC_GPA, mode="shared", tol=1e-3)

    a = law()
    rng = np.random.default_rng(8)
    sym = rng.uniform(-1, 1, size=(3, 3))
    sym = 0.5 * (sym + sym.T)
    d1 = np.broadcast_to(np.eye(3) + 2e-2 * sym, (2, 3, 3)).copy()  # beyond the prior's estimate: relaxed, stored
    s1 = a.stress(d1)
    n1 = a.relaxations
    assert n1 >= 1 and a.db.n == 1 + n1, (n1, a.db.n)
    d2 = d1 + 1e-6 * np.eye(3)  # a step within the estimate of the stored states: predicted, no relaxation
    s2 = a.stress(d2)
    assert a.relaxations == n1 and np.all(a.source >= 0), (a.relaxations, a.source)
    state = pickle.loads(pickle.dumps(a.state_dict()))
    b = law()
    b.load_state_dict(state)
    d3 = d1 + 3e-2 * sym[::-1]  # far: relaxed again, on both
    s3, s3_b = a.stress(d3), b.stress(d3)
    r = _same(s3_b, s3, exact, "shared law: stress after load_state_dict")
    _same(b.energy_density(d3), a.energy_density(d3), exact, "shared law: energy after load_state_dict")
    assert b.relaxations == a.relaxations > n1 and b.db.n == a.db.n
    _same(b.db.stress[: b.db.n], a.db.stress[: a.db.n], exact, "shared law: the table after load_state_dict")
    return {"stress_Pa": s1.tolist(), "stress2_Pa": s2.tolist(), "stress3_Pa": s3.tolist(),
            "db_stress_Pa": a.db.stress[: a.db.n].tolist(), "db_strain": a.db.strain[: a.db.n].tolist(),
            "energy_J_m3": a.energy_density(d3).tolist(), "loaded_vs_original": r,
            "relaxations": a.relaxations}


def case_predict(cls, exact):
    """The warm start moved by Γ : ΔE' (max_steps = 0 keeps it as predicted) and the relative tolerance."""
    from msdem.sample.predict import green_lagrange_lattice, voigt

    rots, _ = _inputs(2)
    rng = np.random.default_rng(7)
    sym = rng.uniform(-1, 1, size=(2, 3, 3))
    d = np.eye(3) + 1e-4 * (sym + np.transpose(sym, (0, 2, 1)))
    out, pos = {}, {}
    for predict in (False, True):
        b = _make(cls, max_steps=0, predict=predict, fmax_rel=1e-3)
        out[predict] = b.relax(d)
        pos[predict] = _positions_A(b, b.save_positions(), d)
        assert np.all(out[predict]["steps"] == 0)
    f_affine, f_pred = out[False]["max_force_eV_per_A"], out[True]["max_force_eV_per_A"]
    # affine map of the perfect lattice: the force is Φ : E' to first order (1e-4 strain: 1e-3 relative)
    f = np.einsum("nqc,sc->snq", b.force_response, voigt(green_lagrange_lattice(d, rots)))
    induced = np.sqrt(np.max(np.sum(f * f, axis=2), axis=1))
    assert np.allclose(f_affine, induced, rtol=2e-3, atol=0), (f_affine, induced)
    assert np.all(f_pred < 1e-2 * f_affine), (f_pred, f_affine)  # the first-order force is predicted away
    expect_tol = np.minimum(1e-6, np.maximum(1e-8, 1e-3 * induced))
    assert np.allclose(out[True]["tolerance_eV_per_A"], expect_tol, rtol=1e-12, atol=0)
    assert np.array_equal(out[True]["converged"], f_pred <= expect_tol)
    return {"positions_A": pos[True].tolist(), "max_force_eV_per_A": f_pred.tolist(),
            "affine_force_eV_per_A": f_affine.tolist()}


SUITE = {name: globals()[f"case_{name}"] for name in CASES}


def _cross_load(cpu_cls, cuda_cls) -> dict:
    """A CPU state resumed on the CUDA back end: the same next relaxation as on the CPU."""
    _, (d1, d2, _) = _inputs(2)
    cpu = _make(cpu_cls)
    cpu.relax(d1)
    gpu = _make(cuda_cls)
    gpu.load_state_dict(cpu.state_dict())
    out_c, out_g = cpu.relax(d2), gpu.relax(d2)
    return {"stress_GPa": rel_diff(out_g["stress_GPa"], out_c["stress_GPa"]),
            "positions": rel_diff(gpu.save_positions(), cpu.save_positions()),
            "steps_equal": out_g["steps"].tolist() == out_c["steps"].tolist()}


def _shared_array_lock() -> list:
    """64 simulated threads take one shared array while its allocation is slowed (a 1 ms sleep
    between the simulator's lookup and store, msdem.sample.cuda._lock_simulator_shared_arrays): each
    writes its index, each then sums the array; a thread with a private copy sums garbage."""
    import numba as nb
    from numba.np import numpy_support

    from msdem.sample.cuda import cuda_module

    global cuda  # a module global: the simulator swaps it for its fake module inside kernels
    cuda = cuda_module(require_device=False)
    as_dtype = numpy_support.as_dtype

    def slow(dtype):
        time.sleep(1e-3)
        return as_dtype(dtype)

    @cuda.jit
    def kernel(out):
        a = cuda.shared.array(64, nb.int64)
        a[cuda.threadIdx.x] = cuda.threadIdx.x
        cuda.syncthreads()
        total = 0
        for i in range(64):
            total += a[i]
        out[cuda.threadIdx.x] = total

    out = cuda.to_device(np.zeros(64, dtype=np.int64))
    numpy_support.as_dtype = slow
    try:
        kernel[1, 64](out)
    finally:
        numpy_support.as_dtype = as_dtype
    return out.copy_to_host().tolist()


def _child():
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    from msdem.sample import SampleBatch
    from msdem.sample.cuda import CudaSampleBatch

    res = {"shared_lock": _shared_array_lock()}

    for backend, cls in (("cpu", SampleBatch), ("cuda", CudaSampleBatch)):
        res[backend] = {}
        for name, case in SUITE.items():
            t0 = time.perf_counter()
            try:
                data, error = case(cls, exact=backend == "cpu"), None
            except Exception:  # noqa: BLE001 - reported to the parent, which fails the case
                data, error = None, traceback.format_exc()
            res[backend][name] = {"data": data, "error": error, "wall_s": time.perf_counter() - t0}
    res["cross_load"] = _cross_load(SampleBatch, CudaSampleBatch)
    print(json.dumps(res))


# ---- the tests ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def suite():
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    proc = subprocess.run([sys.executable, __file__, "--child"], env=env, capture_output=True, text=True,
                          timeout=900, cwd=ROOT)
    if proc.returncode != 0:
        pytest.fail(f"conformance child failed (rc {proc.returncode}):\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("backend", ["cpu", "cuda"])
def test_backend_conforms(suite, backend, case):
    r = suite[backend][case]
    assert r["error"] is None, f"{backend} {case}:\n{r['error']}"


CROSS = {  # case: the results that must agree between the back ends (CUDA against the CPU)
    "interface": ("cells",),
    "relax": ("stress_GPa", "energy_eV_per_atom", "max_force_eV_per_A", "positions_A", "stress2_GPa", "positions2_A"),
    "save_restore": ("stress_GPa",),
    "checkpoint": ("stress_GPa",),
    "checkpoint_enlarged": ("stress_GPa",),
    "law_adaptive": ("tangent_Pa", "stress_Pa", "stress2_Pa", "energy_J_m3", "e0"),
    "law_tangent": ("tangent_Pa", "stress_Pa", "energy_J_m3", "positions_after"),
    "law_shared": ("stress_Pa", "stress2_Pa", "stress3_Pa", "db_stress_Pa", "db_strain", "energy_J_m3"),
    "predict": ("positions_A", "affine_force_eV_per_A"),
}


@pytest.mark.parametrize("case", CASES)
def test_cuda_gives_the_cpu_numbers(suite, case):
    cpu, cuda = suite["cpu"][case]["data"], suite["cuda"][case]["data"]
    if cpu is None or cuda is None:
        pytest.fail(f"{case} failed on a back end (see test_backend_conforms)")
    for key in CROSS[case]:
        assert rel_diff(cuda[key], cpu[key]) < REL, (case, key, rel_diff(cuda[key], cpu[key]))
    for key in ("steps", "steps2", "relaxations"):
        if key in cpu:
            assert cuda[key] == cpu[key], (case, key)


def test_checkpoint_states_have_one_format(suite):
    """Both back ends write the same state keys and shapes (a checkpoint names no back end)."""
    cpu, cuda = suite["cpu"]["checkpoint"]["data"]["state"], suite["cuda"]["checkpoint"]["data"]["state"]
    assert sorted(cpu) == sorted(cuda)
    for key in cpu:
        assert np.shape(cpu[key]) == np.shape(cuda[key]), key
    assert cpu["count"] == cuda["count"] and cpu["nbr_j"] == cuda["nbr_j"] and cpu["nbr_shift"] == cuda["nbr_shift"]


def test_missing_method_fails_at_construction():
    from msdem.sample.backend import SampleBackend
    from msdem.sample.cuda import CudaSampleBatch
    from msdem.sample.engine import SampleBatch
    from msdem.sample.state import SampleSettings
    from msdem.tersoff import PAPER_TABLE2

    assert issubclass(SampleBatch, SampleBackend) and issubclass(CudaSampleBatch, SampleBackend)
    assert not SampleBatch.__abstractmethods__ and not CudaSampleBatch.__abstractmethods__

    class Partial(SampleBackend):  # everything but _relax
        def _init_storage(self, frac):
            pass

        def _alloc(self, k):
            pass

        def _read(self, name):
            pass

        def _write(self, name, value):
            pass

    with pytest.raises(TypeError, match="_relax"):
        Partial(PAPER_TABLE2, np.eye(3)[None], SampleSettings.from_config(cells=1), a_A=A_A, seed=0, sample_ids=None,
                response=None)


def test_simulator_shares_one_array_per_block(suite):
    assert suite["shared_lock"] == [sum(range(64))] * 64, suite["shared_lock"]


def test_cpu_checkpoint_resumes_on_cuda(suite):
    r = suite["cross_load"]
    assert r["stress_GPa"] < REL and r["positions"] < REL and r["steps_equal"], r


# ---- a scene through the CLI -------------------------------------------------------------------------------
SCENE = {"kind": "tension", "cells": [1, 1, 1], "size_nm": [10, 10, 10], "strain_max": 1e-3, "increments": 1,
         "deform_steps": 1, "stabilize_steps": 3, "max_stabilize_steps": 3}  # 6 elements, 3 increments of 4 macro steps


def _scene_cmd(tmp_path, backend, outdir, *extra):
    cfg = tmp_path / f"{backend}.yaml"
    cfg.write_text(yaml.safe_dump({
        "reference": "config/reference/silicon.yaml", "potential": "config/potentials/paper_table2.tersoff",
        "targets": {"source": "tabulated"},
        "dem": {"seed": 2, "backend": backend, "sample": {"cells": 1, "fmax_eV_A": 1e-3},
                "scenes": {"tension_tiny": SCENE}}}))
    code = f"import sys; sys.setswitchinterval({SWITCH_INTERVAL_S}); from msdem.cli import main; sys.exit(main())"
    return [sys.executable, "-c", code, "dem-scene", "--config", str(cfg), "--scene", "tension_tiny",
            "--potential", str(POTENTIAL), "--outdir", str(outdir), "--checkpoint-every", "3", *extra]


def test_cuda_scene_with_checkpoints_and_resume_gives_the_cpu_numbers(tmp_path):
    """`msdem dem-scene` with dem.backend: cuda (simulator), checkpoints every 3 macro steps, killed
    after its first checkpoint and resumed: the CPU run's E, ν and relaxation counts."""
    sim = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    cpu_log = tmp_path / "cpu.log"
    with open(cpu_log, "w") as log:
        cpu = subprocess.Popen(_scene_cmd(tmp_path, "cpu", tmp_path / "cpu"), cwd=ROOT, stdout=log, stderr=log)
    run_dir = tmp_path / "cuda"
    first = subprocess.Popen(_scene_cmd(tmp_path, "cuda", run_dir, "--resume"), cwd=ROOT, env=sim,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = run_dir / "checkpoint.pkl"
    deadline = time.time() + 300
    while not ckpt.exists() and first.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert first.poll() is None, "the CUDA run ended (or failed) before its first checkpoint"
    first.send_signal(signal.SIGKILL)
    first.wait()
    assert ckpt.exists() and not (run_dir / "summary.json").exists()
    resumed = subprocess.run(_scene_cmd(tmp_path, "cuda", run_dir, "--resume"), cwd=ROOT, env=sim,
                             capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-4000:]
    resumed_at = re.search(r"resuming from \S*checkpoint\.pkl\S* at macro step [36]\b", resumed.stderr)
    assert resumed_at, resumed.stderr[-2000:]
    assert cpu.wait(timeout=600) == 0, cpu_log.read_text()[-4000:]
    ref = json.loads((tmp_path / "cpu" / "summary.json").read_text())
    res = json.loads((run_dir / "summary.json").read_text())
    for key in ("E_GPa", "nu"):
        assert res[key] == pytest.approx(ref[key], rel=REL), key
    for key in ("macro_steps", "relaxations", "atom_steps", "unconverged_relaxations"):
        assert res[key] == ref[key], key
    assert not ckpt.exists()


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        _child()
