"""The LAMMPS child of msdem/stability/isolate.py stops when the msdem process that started it is killed
(found by benchmarks/soak.py: a `kill -9` of Snakemake stopped the stability job, msdem.parent_watch,
but its LAMMPS child ran on, an orphan holding a core, and its temporary folder stayed behind)."""

import subprocess
import sys
import time
from pathlib import Path

import pytest

from msdem.stability.isolate import run_isolated

ROOT = Path(__file__).resolve().parents[2]
PARENT = ("import sys; sys.path.insert(0, sys.argv[1]); from msdem.stability.isolate import run_isolated; "
          "print(run_isolated('time:sleep', (60,), 120))")


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_isolated_run_returns_its_result():
    assert run_isolated("math:hypot", (3.0, 4.0), 60) == 5.0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux /proc and pidfd")
def test_child_stops_when_its_parent_is_killed(tmp_path):
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(ROOT)], env={"TMPDIR": str(tmp_path), "PATH": ""})
    try:
        deadline = time.time() + 60
        while not (kids := children(parent.pid)) and time.time() < deadline:
            time.sleep(0.05)
        assert len(kids) == 1, "no child started"
        time.sleep(1.0)  # the child is in its 60 s run (its watch set up at start)
        work = list(tmp_path.glob("msdem_md_child_*"))
        assert len(work) == 1
        parent.kill()
        parent.wait()
        deadline = time.time() + 10
        while alive(kids[0]) and time.time() < deadline:
            time.sleep(0.05)
        assert not alive(kids[0]), "the LAMMPS child outlived its killed parent"
        assert not work[0].exists(), "the child left the killed parent's temporary folder behind"
    finally:
        parent.kill()
        for k in children(parent.pid):
            subprocess.run(["kill", "-9", str(k)])
