"""Elements distributed over MPI ranks give the serial run (to round-off); the partition and the
launcher detection; per-rank checkpoints resume only together."""

from __future__ import annotations

import copy
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from msdem.dem.parallel import SerialComm, block_range, get_comm, launched_by_mpi

ROOT = Path(__file__).resolve().parents[2]
POTENTIAL = ROOT / "config" / "potentials" / "paper_table2.tersoff"
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.prefix) / "bin")) or shutil.which("mpiexec")

CONFIG = {
    "dem": {
        "seed": 3, "dt_safety": 0.5,
        "sample": {"cells": 1, "fmax_eV_A": 1e-6, "skin_A": 0.5},
        "coupling": {"mode": "full", "tol": 1e-4},
        "scenes": {
            "plate_small": {"kind": "plate", "cells": [8, 1, 1], "size_nm": [80, 10, 10], "ramp_elements": 4},
            "tension_small": {"kind": "tension", "cells": [2, 1, 1], "size_nm": [20, 10, 10], "increments": 2},
        },
    }
}


@pytest.mark.parametrize("n", [0, 1, 5, 12, 13])
@pytest.mark.parametrize("size", [1, 2, 3, 7])
def test_block_range_covers_every_element_once(n, size):
    blocks = [block_range(n, size, r) for r in range(size)]
    assert blocks[0][0] == 0 and blocks[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(blocks, blocks[1:]))
    lengths = [hi - lo for lo, hi in blocks]
    assert max(lengths) - min(lengths) <= 1


@pytest.mark.parametrize("partition", ["cyclic", "block"])
@pytest.mark.parametrize("size", [1, 2, 3])
def test_partitions_own_every_element_once(partition, size):
    owned = []
    for rank in range(size):
        comm = SerialComm(partition)
        comm.size, comm.rank = size, rank
        owned.append(comm.owned(13))
    assert sorted(np.concatenate(owned).tolist()) == list(range(13))
    assert max(map(len, owned)) - min(map(len, owned)) <= 1
    in_rank_order = np.concatenate(owned)  # what gathering the ranks' rows yields
    values = np.arange(13.0) ** 2
    assert SerialComm().gather_elements(values[in_rank_order], in_rank_order).tolist() == values.tolist()
    with pytest.raises(ValueError, match="partition 'stripes'"):
        SerialComm("stripes")


def test_plain_run_does_not_start_mpi(monkeypatch):
    for var in ("PMI_SIZE", "PMIX_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS"):
        monkeypatch.delenv(var, raising=False)
    assert not launched_by_mpi()
    assert isinstance(get_comm("auto"), SerialComm) and get_comm("off").size == 1
    monkeypatch.setenv("PMI_SIZE", "4")
    assert launched_by_mpi()
    with pytest.raises(ValueError, match="mpi mode"):
        get_comm("sometimes")


def test_one_gpu_per_node_local_rank():
    from msdem.dem.parallel import device_for_rank

    comm = SerialComm()
    got = []
    for local in range(4):
        comm.local_rank = local
        got.append(device_for_rank(comm, 4))
    assert got == [0, 1, 2, 3]
    comm.local_rank = 5
    assert device_for_rank(comm, 4) == 1  # more ranks than GPUs: shared round-robin
    with pytest.raises(RuntimeError, match="shows no GPU"):
        device_for_rank(comm, 0)


def test_law_must_match_the_owned_elements():
    from msdem.dem.mesh import box_mesh
    from msdem.dem.model import DEM

    class TwoRanks(SerialComm):
        size, rank = 2, 1

    class Law:  # a law with samples for all 12 elements, handed to a rank owning 6
        n_elements, density_kg_m3 = 12, 2330.0

        def max_wave_speed(self):
            return 9000.0

    with pytest.raises(ValueError, match="rank 1: the material law has 12 samples for 6 own elements"):
        DEM(box_mesh((2, 1, 1), (1e-8,) * 3), Law(), comm=TwoRanks())


def test_inverted_element_is_named_by_its_global_index():
    from msdem.dem.mesh import box_mesh
    from msdem.dem.model import DEM, DivergenceError, LinearElasticLaw

    class SecondOfTwo(SerialComm):  # rank 1 of 2, cyclic: elements 1, 3, 5, ...
        size, rank = 2, 1

    mesh = box_mesh((2, 1, 1), (1e-8,) * 3)
    dem = DEM(mesh, LinearElasticLaw.isotropic(160e9, 0.22, 2330.0), comm=SecondOfTwo())
    assert dem.owned.tolist() == list(range(1, 12, 2))
    state = dem.initial_state()
    nodes = state.nodes.copy()
    node = mesh.tets[5, 0]  # push a vertex of element 5 through the opposite face
    nodes[node] += 3.0 * (mesh.nodes[mesh.tets[5, 1:]].mean(axis=0) - nodes[node])
    state.nodes = nodes
    with pytest.raises(DivergenceError, match=r"element (\d+) is inverted") as err:
        dem.evaluate(state)
    first = int(err.value.args[0].split("element ")[1].split()[0])
    assert first in dem.owned  # a global index of one of this rank's elements
    with pytest.raises(ValueError, match="3 MPI ranks for 2 elements"):
        class ThreeRanks(SerialComm):
            size, rank = 3, 0

        from msdem.dem.mesh import TetMesh

        two = TetMesh(mesh.nodes, mesh.tets[:2], mesh.shifts[:2], mesh.period, mesh.periodic)
        DEM(two, LinearElasticLaw.isotropic(160e9, 0.22, 2330.0), comm=ThreeRanks())


def test_rank_checkpoints_resume_at_the_newest_common_step(tmp_path):
    from msdem.dem.checkpoint import Checkpointer

    class Fake(SerialComm):  # rank 0 of 2; the other rank holds checkpoints at the steps `other`
        size, rank = 2, 0

        def __init__(self, other):
            super().__init__()
            self.other = other

        def allgather(self, value):
            return [value, self.other]

    ck = Checkpointer(tmp_path / "checkpoint.pkl", 10, "key", resume=True, comm=Fake(other=[10, 20]))
    assert ck.path.name == "checkpoint.rank0of2.pkl"
    ck.save({"step": 10, "x": 1})
    ck.save({"step": 20, "x": 2})
    assert ck.prev.exists()
    assert ck.load() == {"step": 20, "x": 2}
    ck.comm.other = [10]  # the other rank was killed before it saved step 20
    assert ck.load() == {"step": 10, "x": 1}
    ck.comm.other = []  # the other rank has no checkpoint
    assert ck.load() is None
    ck.clear()
    assert not ck.path.exists() and not ck.prev.exists()


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (the mpich wheel provides one)")
def test_two_ranks_killed_and_resumed_give_the_uninterrupted_run(tmp_path):
    if importlib.util.find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed")
    config = copy.deepcopy({**yaml.safe_load((ROOT / "config" / "ci.yaml").read_text()), **CONFIG})
    config["dem"]["scenes"]["plate_long"] = {"kind": "plate", "cells": [16, 1, 1], "size_nm": [160, 10, 10],
                                             "ramp_elements": 4}
    cfg = tmp_path / "config.yaml"
    cfg.write_text(yaml.safe_dump(config, sort_keys=False))
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}

    def cmd(outdir, *extra):
        return [MPIEXEC, "-n", "2", sys.executable, "-m", "msdem.cli", "dem", "--config", str(cfg), "--scene",
                "plate_long", "--potential", str(POTENTIAL), "--outdir", str(outdir), "--threads", "1", *extra]

    subprocess.run(cmd(tmp_path / "ref"), check=True, capture_output=True, env=env, timeout=600)
    ref = json.loads((tmp_path / "ref" / "summary.json").read_text())
    run = tmp_path / "run"
    proc = subprocess.Popen(cmd(run, "--checkpoint-every", "5", "--resume"), env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while len(list(run.glob("checkpoint.rank*of2.pkl.prev"))) < 2 and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed; make the scene longer"
    os.killpg(proc.pid, signal.SIGKILL)  # mpiexec and both ranks
    proc.wait()
    assert not (run / "summary.json").exists()
    again = subprocess.run(cmd(run, "--checkpoint-every", "5", "--resume"), check=True, capture_output=True,
                           text=True, env=env, timeout=600)
    assert "resuming from" in again.stderr  # it continued, it did not start afresh
    res = json.loads((run / "summary.json").read_text())
    assert res["measured_m_s"] == pytest.approx(ref["measured_m_s"], rel=1e-12)
    assert res["macro_steps"] == ref["macro_steps"] and res["relaxations"] == ref["relaxations"]
    assert not list(run.glob("checkpoint*"))


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (the mpich wheel provides one)")
@pytest.mark.parametrize("scene,partition", [("plate_small", "cyclic"), ("plate_small", "block"),
                                             ("tension_small", "cyclic")])
def test_two_ranks_match_the_serial_run(tmp_path, scene, partition):
    from msdem.scenes.run import run_scene

    if importlib.util.find_spec("mpi4py") is None:  # not imported here: that would start MPI in pytest
        pytest.skip("mpi4py not installed")
    config = {**yaml.safe_load((ROOT / "config" / "ci.yaml").read_text()), **CONFIG}
    config_path = tmp_path / "config.yaml"
    config_path.write_text(yaml.safe_dump(config, sort_keys=False))
    serial = run_scene(config, scene, str(POTENTIAL), tmp_path / "serial")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "msdem.cli", "dem", "--config", str(config_path), "--scene", scene,
           "--potential", str(POTENTIAL), "--outdir", str(tmp_path / "mpi"), "--threads", "1", "--partition", partition]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "2 MPI ranks" in proc.stdout
    dist = json.loads((tmp_path / "mpi" / "summary.json").read_text())
    assert dist["mpi_ranks"] == 2 and serial["mpi_ranks"] == 1 and len(dist["atom_steps_per_rank"]) == 2
    assert sum(dist["atom_steps_per_rank"]) == dist["atom_steps"]
    # the same relaxations, step for step: the samples followed the same paths
    for key in ("relaxations", "atom_steps", "macro_steps", "elements", "unconverged_relaxations"):
        assert dist[key] == serial[key], key
    import xarray as xr

    a = xr.load_dataset(tmp_path / "serial" / f"{scene}.nc")
    b = xr.load_dataset(tmp_path / "mpi" / f"{scene}.nc")
    for name in a.data_vars:
        x, y = a[name].values, b[name].values
        # round-off relative to the scene's stress (the lateral stress of free faces is ~0 itself)
        ref = a["stress_xx"].values if name.startswith("stress") else x
        scale = np.max(np.abs(ref)) or 1.0
        assert np.max(np.abs(x - y)) <= 1e-10 * scale, name
    key = "E_GPa" if scene.startswith("tension") else "measured_m_s"
    assert dist[key] == pytest.approx(serial[key], rel=1e-10)
    assert not list((tmp_path / "mpi").glob("checkpoint*"))


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (the mpich wheel provides one)")
def test_one_failing_rank_stops_them_all(tmp_path):
    """Only rank 0 writes the outputs, and here it cannot (the netCDF file's name is taken by a folder):
    it must abort both ranks, not leave rank 1 waiting at the final barrier. No checkpoints, so no
    other rank writes anything."""
    if importlib.util.find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed")
    config = {**yaml.safe_load((ROOT / "config" / "ci.yaml").read_text()), **CONFIG}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    (tmp_path / "out" / "tension_small.nc").mkdir(parents=True)
    (tmp_path / "out" / "tension_small.nc" / "keep").write_text("a non-empty folder where the output file goes")
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "msdem.cli", "dem", "--config", str(tmp_path / "config.yaml"),
           "--scene", "tension_small", "--potential", str(POTENTIAL), "--outdir", str(tmp_path / "out"),
           "--threads", "1", "--checkpoint-every", "0"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    assert proc.returncode != 0
    assert "msdem: error (rank 0):" in proc.stderr
    assert "(rank 1)" not in proc.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


def test_an_outdir_that_is_a_file_stops_every_rank_before_the_run(tmp_path):
    """Every rank writes its checkpoint into the output folder: a file there is refused before the run
    (by whichever rank reports first), not at the first checkpoint."""
    if importlib.util.find_spec("mpi4py") is None:
        pytest.skip("mpi4py not installed")
    config = {**yaml.safe_load((ROOT / "config" / "ci.yaml").read_text()), **CONFIG}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    (tmp_path / "blocked").write_text("a file where the output folder should be")
    cmd = [MPIEXEC, "-n", "2", sys.executable, "-m", "msdem.cli", "dem", "--config", str(tmp_path / "config.yaml"),
           "--scene", "tension_small", "--potential", str(POTENTIAL), "--outdir", str(tmp_path / "blocked"),
           "--threads", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    assert proc.returncode != 0
    assert f"--outdir {tmp_path / 'blocked'}: exists and is not a folder" in proc.stderr
    assert (tmp_path / "blocked").read_text().startswith("a file")


def test_checkpoint_file_is_never_absent_while_saving(tmp_path, monkeypatch):
    """save() renames the new file over the old only after the old has its `.prev` name: a kill at any
    point leaves checkpoint.pkl in place (a kill between two renames had left only `.prev`)."""
    import os

    from msdem.dem.checkpoint import Checkpointer

    ck = Checkpointer(tmp_path / "checkpoint.pkl", 5, "key", resume=True)
    ck.save({"step": 5})
    real_replace, seen = os.replace, []

    def replace(src, dst):
        seen.append(ck.path.exists())
        real_replace(src, dst)
        seen.append(ck.path.exists())

    monkeypatch.setattr(os, "replace", replace)
    ck.save({"step": 10})
    assert seen and all(seen)
    assert ck.load()["step"] == 10 and ck._load_file(ck.prev)["step"] == 5
