"""Process isolation of a LAMMPS run: a function called in a fresh (spawned) Python process, so that
even a crash of the library becomes a record ({"error": ...}) and the screen goes on.

`run_isolated("package.module:function", args, timeout_s)` pickles `args`, runs
`function(*args)` in a child (`python -c`, no fork of this process, no re-import of __main__),
and returns its dict, or {"error": "..."} when the child timed out, died or raised. The child stops
when this process dies (msdem.parent_watch.exit_with), removing the temporary folder it was given.
"""

from __future__ import annotations

import tempfile


def child_main() -> None:
    """Entry of the isolated child: `python -c ...` with the target, the input and output pickle paths."""
    import importlib
    import os
    import pickle
    import shutil
    import sys

    from msdem.parent_watch import exit_with

    target, src, dst = sys.argv[1], sys.argv[2], sys.argv[3]
    parent = int(sys.argv[4]) if len(sys.argv) > 4 else None
    if parent is not None:  # a killed parent (its Snakemake gone, kill -9) leaves no orphaned LAMMPS run behind
        work = os.path.dirname(src)  # the parent's temporary folder, which it can no longer remove
        if os.getppid() != parent:
            shutil.rmtree(work, ignore_errors=True)
            sys.exit(f"msdem: the process that started this LAMMPS run (pid {parent}) is gone")
        exit_with(parent, f"msdem (pid {parent}), which started this LAMMPS run",
                  lambda: shutil.rmtree(work, ignore_errors=True))
    with open(src, "rb") as fh:
        args = pickle.load(fh)
    try:
        module, name = target.split(":")
        result = getattr(importlib.import_module(module), name)(*args)
    except BaseException as exc:  # noqa: BLE001 - report anything to the parent
        result = {"error": f"stability worker failed: {type(exc).__name__}: {exc}"}
    with open(dst, "wb") as fh:
        pickle.dump(result, fh)


def child_environment(environ) -> dict:
    """The LAMMPS child's environment: the parent's without the process-manager variables (PMI_*, PMIX_*)
    a Slurm job step sets: the child is a serial run of its own, and MPICH's MPI_Init in it would try
    to join the step's PMI and abort ("PMI_Init returned -1") under MpiDefault=pmi2 or pmix."""
    return {k: v for k, v in environ.items() if not k.startswith(("PMI_", "PMIX_"))}


def run_isolated(target: str, args: tuple, timeout_s) -> dict:
    """`target(*args)` ("module:function") in a fresh Python process (no fork of this one)."""
    import os
    import pickle
    import subprocess
    import sys

    with tempfile.TemporaryDirectory(prefix="msdem_md_child_") as work:
        src, dst = os.path.join(work, "in.pkl"), os.path.join(work, "out.pkl")
        with open(src, "wb") as fh:
            pickle.dump(args, fh)
        cmd = [sys.executable, "-c", "from msdem.stability.isolate import child_main; child_main()", target, src, dst,
               str(os.getpid())]
        env = child_environment(os.environ)
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=env)
        except subprocess.TimeoutExpired:
            return {"error": f"LAMMPS run timed out after {timeout_s} s"}
        if not os.path.exists(dst):
            tail = " ".join(proc.stderr.split()[-30:])
            how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
            return {"error": f"LAMMPS process died ({how}) before reporting: {tail}"}
        with open(dst, "rb") as fh:
            return pickle.load(fh)


__all__ = ["run_isolated", "child_environment", "child_main"]
