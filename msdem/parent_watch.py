"""An `msdem` command run by Snakemake stops when that Snakemake process dies.

Snakemake runs a job as `bash -c "msdem ... > log 2>&1 && ..."`; a `kill -9` of Snakemake leaves the
shell and the command running (orphans holding the cores, still writing the outputs that the
recovering run, `--rerun-incomplete`, writes again). `exit_with_snakemake()` finds the nearest
ancestor process that is Snakemake and, on Linux, waits on a pidfd of it in a daemon thread: when it
exits, this process logs one line and terminates itself with SIGTERM (the default action: exit;
Snakemake's own SIGTERM on a cancelled job does the same). Nothing happens outside Snakemake.
`exit_with(pid, ...)` does the same for any process: the LAMMPS child of msdem/stability/isolate.py
stops with the msdem command that started it.
"""

from __future__ import annotations

import os
import select
import signal
import sys
import threading
from pathlib import Path


def _ancestors():
    """(pid, argv) of this process's ancestors, the parent first (Linux /proc)."""
    pid = os.getppid()
    while pid > 1:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            argv = [a.decode(errors="replace") for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]
        except OSError:
            return
        yield pid, argv
        pid = int(stat.rsplit(")", 1)[1].split()[1])  # "pid (comm) state ppid ..."


def is_snakemake(argv: list[str]) -> bool:
    """`snakemake ...`, `python .../bin/snakemake ...` or `python -m snakemake ...`."""
    return any(os.path.basename(a) == "snakemake" for a in argv[:2]) or argv[1:3] == ["-m", "snakemake"]


def exit_with_snakemake() -> int | None:
    """Terminate this process when its Snakemake ancestor dies; that ancestor's pid, or None (no
    Snakemake above this process, or no pidfd on this system)."""
    if not sys.platform.startswith("linux") or not hasattr(os, "pidfd_open"):
        return None
    pid = next((p for p, argv in _ancestors() if is_snakemake(argv)), None)
    if pid is None:
        return None
    return pid if exit_with(pid, f"Snakemake (pid {pid})") else None


def exit_with(pid: int, what: str, before_exit=None) -> bool:
    """Terminate this process (SIGTERM) when process `pid` exits, after one log line naming `what` and
    `before_exit()` (a clean-up) if given; False where it cannot be watched (gone, no pidfd)."""
    if not hasattr(os, "pidfd_open"):
        return False
    try:
        fd = os.pidfd_open(pid)
    except OSError:  # already gone, or a kernel before 5.3
        return False

    def wait() -> None:
        select.select([fd], [], [])  # readable once the process has exited
        try:
            if before_exit is not None:
                before_exit()
            print(f"msdem: {what} has exited: stopping this job (pid {os.getpid()})", file=sys.stderr, flush=True)
        except OSError:  # stderr a pipe to the process that died (BrokenPipeError): stop all the same
            pass
        finally:
            os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=wait, name="parent-watch", daemon=True).start()
    return True
