"""Elements distributed over MPI ranks: each rank owns a contiguous block of elements and their
atomic samples; every rank holds all vertices and runs the same vertex Verlet.

Which elements a rank owns: `block` (contiguous runs of element indices: slabs of a box mesh) or
`cyclic` (element e on rank e mod P: every region spread over all ranks, so a wave front that has
reached only part of the body still loads every rank; the default, since the vertices are
replicated anyway and locality buys nothing here). Per macro step a rank computes D_e, the sample stresses and the face forces (eq. 5–11) of its own
elements only, then the partial vertex forces are summed over the ranks (one Allreduce of 3N
doubles). Small global quantities (mean stress, strain energy, the divergence check) are sums or
minima over the ranks. With one rank (or no MPI launcher) the same code runs on `SerialComm` and
the arithmetic is exactly the serial one.

MPI is used only when the process was started by an MPI launcher (mpiexec/mpirun/srun: the PMI,
PMIx, Open MPI or Slurm task variables are set), so a plain `msdem dem ...` never initializes MPI.
"""

from __future__ import annotations

import logging
import os

import numpy as np

log = logging.getLogger(__name__)

#: environment variables set by MPI launchers (MPICH hydra, PMIx, Open MPI, Slurm srun)
_LAUNCHER_SIZE_VARS = ("PMI_SIZE", "PMIX_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "SLURM_STEP_NUM_TASKS")


PARTITIONS = ("cyclic", "block")


class SerialComm:
    """The one-rank communicator: every reduction returns its input."""

    rank = 0
    size = 1
    local_rank = 0

    def __init__(self, partition: str = "cyclic"):
        if partition not in PARTITIONS:
            raise ValueError(f"partition {partition!r}: expected one of {PARTITIONS}")
        self.partition = partition
        self.reduced_bytes = 0  # bytes entering reductions on this rank (0 here: nothing is sent)
        self.reductions = 0

    def owned(self, n_items: int) -> np.ndarray:
        """Indices of this rank's elements, ascending (all of them on one rank)."""
        if self.partition == "block":
            lo, hi = block_range(n_items, self.size, self.rank)
            return np.arange(lo, hi)
        return np.arange(self.rank, n_items, self.size)

    @property
    def is_root(self) -> bool:
        return self.rank == 0

    def sum(self, array):
        return array

    def min(self, value):
        return value

    def gather_rows(self, array):
        """The rows of every rank, concatenated in rank order (on every rank)."""
        return array

    def gather_elements(self, array, owned):
        """Per-element rows of all ranks in global element order (on every rank)."""
        rows, index = self.gather_rows(np.asarray(array)), self.gather_rows(np.asarray(owned))
        out = np.empty_like(rows)
        out[index] = rows
        return out

    def allgather(self, value) -> list:
        """Every rank's value, in rank order (on every rank)."""
        return [value]

    def agree(self, value) -> bool:
        """True when every rank passes the same value (used before a collective decision)."""
        values = self.allgather(value)
        return all(v == values[0] for v in values)

    def barrier(self) -> None:
        pass

    def abort(self, code: int) -> None:
        """Stop every rank (a rank that fails alone would leave the others waiting in a collective)."""


class MPIComm(SerialComm):
    """mpi4py's COMM_WORLD behind the same small interface; counts what the reductions move."""

    def __init__(self, comm=None, partition: str = "cyclic"):
        super().__init__(partition)
        if comm is None:
            from mpi4py import MPI

            comm = MPI.COMM_WORLD
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        from mpi4py import MPI

        node = comm.Split_type(MPI.COMM_TYPE_SHARED)  # the ranks sharing this node's memory (and GPUs)
        self.local_rank = node.Get_rank()
        node.Free()

    def sum(self, array):
        from mpi4py import MPI

        a = np.ascontiguousarray(array, dtype=float)
        out = np.empty_like(a)
        self.comm.Allreduce(a, out, op=MPI.SUM)
        self.reduced_bytes += a.nbytes
        self.reductions += 1
        return out

    def min(self, value):
        from mpi4py import MPI

        self.reductions += 1
        return self.comm.allreduce(value, op=MPI.MIN)

    def gather_rows(self, array):
        parts = self.comm.allgather(np.asarray(array))
        return np.concatenate(parts)

    def allgather(self, value) -> list:
        return self.comm.allgather(value)

    def barrier(self) -> None:
        self.comm.Barrier()

    def abort(self, code: int) -> None:
        import sys

        sys.stdout.flush()
        sys.stderr.flush()
        self.comm.Abort(code)


def launcher_size() -> int:
    """How many ranks the launcher (mpiexec, mpirun, srun) says it started; 1 without one."""
    size = 1
    for var in _LAUNCHER_SIZE_VARS:
        try:
            size = max(size, int(os.environ.get(var, "1")))
        except ValueError:
            continue
    return size


def launched_by_mpi() -> bool:
    """True when an MPI launcher started this process with more than one rank."""
    return launcher_size() > 1


def get_comm(mode: str = "auto", partition: str = "cyclic") -> SerialComm:
    """'auto': MPI when launched by mpiexec/srun with several ranks; 'on': always MPI; 'off': serial."""
    if mode not in ("auto", "on", "off"):
        raise ValueError(f"mpi mode {mode!r}: expected 'auto', 'on' or 'off'")
    if mode == "off" or (mode == "auto" and not launched_by_mpi()):
        return SerialComm(partition)
    try:
        comm = MPIComm(partition=partition)
    except ImportError as exc:
        raise RuntimeError("started under an MPI launcher but mpi4py is not importable "
                           f"({exc}); install msdem's dependencies or pass --mpi off") from exc
    if comm.size == 1 and launcher_size() > 1:  # never P independent serial runs writing the same files
        raise RuntimeError(f"the launcher started {launcher_size()} processes but MPI sees one rank: mpi4py's MPI "
                           "library does not match the launcher (with srun, try `srun --mpi=pmi2`, or mpiexec; --mpi off for one serial run)")
    return comm if comm.size > 1 or mode == "on" else SerialComm(partition)


def device_for_rank(comm, n_gpus: int) -> int:
    """The GPU of this rank: its node-local rank modulo the node's GPUs (one rank per GPU when the
    launcher starts as many ranks per node as there are GPUs; more ranks share them round-robin)."""
    if n_gpus < 1:
        raise RuntimeError(f"rank {comm.rank}: dem.backend is 'cuda' but this node shows no GPU")
    # (with Slurm's --ntasks-per-gpu=1 every task sees just its own GPU: n_gpus = 1, device 0)
    log.debug("rank %d (node-local %d): GPU %d of %d", comm.rank, comm.local_rank, comm.local_rank % n_gpus, n_gpus)
    return comm.local_rank % n_gpus


def block_range(n_items: int, size: int, rank: int) -> tuple[int, int]:
    """[lo, hi) of rank's contiguous block: sizes differ by at most one (the first ranks larger)."""
    base, extra = divmod(n_items, size)
    lo = rank * base + min(rank, extra)
    return lo, lo + base + (1 if rank < extra else 0)
