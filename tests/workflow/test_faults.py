"""I/O faults: a full disk (a 64 KiB tmpfs, mounted when this runs as root; else a fake write that raises
ENOSPC) fails a write in one line naming the file, leaves no temporary file and the previous good file
intact; outputs get the user's umask; malformed inputs (JSON, non-UTF-8, netCDF, checkpoints) are one
line naming the file; a failing report job leaves the last good report (results/report/last_good/)."""

import errno
import json
import logging
import os
import pickle
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from msdem import io_utils
from msdem.dem.checkpoint import Checkpointer
from msdem.errors import InputError
from msdem.io_utils import atomic_savefig, atomic_write_json, atomic_write_netcdf, atomic_write_text, open_netcdf

ROOT = Path(__file__).resolve().parents[2]
ENOSPC_TEXT = os.strerror(errno.ENOSPC)  # "No space left on device"


def _msdem(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "msdem.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.fixture
def small_disk(tmp_path):
    """A 64 KiB tmpfs folder (root only; skipped elsewhere: the fake below covers the same code)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (not root)")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


def _left(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_full_disk_fails_a_json_write_in_one_line_leaving_the_old_file(small_disk):
    path = small_disk / "summary.json"
    atomic_write_json(path, {"good": 1})
    with pytest.raises(OSError) as exc:
        atomic_write_json(path, {"big": list(range(30000))})  # ~200 KB
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(path)
    assert json.loads(path.read_text()) == {"good": 1} and _left(small_disk) == ["summary.json"]


def test_full_disk_fails_netcdf_and_figures_naming_the_file(small_disk):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    nc = small_disk / "scene.nc"
    with pytest.raises(OSError) as exc:  # netCDF's own error is "RuntimeError: NetCDF: HDF error"
        atomic_write_netcdf(xr.Dataset({"v": (("x",), np.random.default_rng(0).random(20000))}), nc)
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(nc)
    fig, ax = plt.subplots(figsize=(20, 20))
    ax.imshow(np.random.default_rng(1).random((500, 500)))
    with pytest.raises(OSError) as exc:
        atomic_savefig(fig, small_disk / "f.png", dpi=100)
    plt.close(fig)
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(small_disk / "f.png")
    assert _left(small_disk) == []


def test_full_disk_during_a_checkpoint_keeps_the_last_one(small_disk):
    ck = Checkpointer(small_disk / "checkpoint.pkl", 5, "key", resume=True)
    ck.save({"step": 5, "x": np.zeros(10)})
    with pytest.raises(OSError) as exc:
        ck.save({"step": 10, "x": np.random.default_rng(0).random(20000)})  # 160 KB of floats
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(ck.path)
    assert ck.load()["step"] == 5
    assert not [n for n in _left(small_disk) if n.endswith(".tmp")]


def test_full_disk_under_the_msdem_command_is_one_line(small_disk, tmp_path):
    summary, baseline = tmp_path / "summary.json", small_disk / "baseline.json"
    summary.write_text(json.dumps({f"quantity_{i}": float(i) for i in range(5000)}))
    atomic_write_json(baseline, {"values": {}, "tolerances": {"*": {"rel": 1e-6}}})
    before = baseline.read_text()
    proc = _msdem("regress", str(summary), str(baseline), "--update")
    assert proc.returncode == 2
    assert proc.stderr == f"msdem: error: {baseline}: {ENOSPC_TEXT}\n"
    assert baseline.read_text() == before and _left(small_disk) == ["baseline.json"]


def test_a_failing_write_cleans_up_without_a_small_disk(tmp_path, monkeypatch):
    """The same contract with the write faked to fail (where no tmpfs can be mounted)."""
    path = tmp_path / "report.md"
    atomic_write_text(path, "good\n")

    class Full:
        def __init__(self, name, mode):
            self.fh = open(name, mode)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            self.fh.write(data[: len(data) // 2])  # half of it written, then the disk is full
            raise OSError(errno.ENOSPC, ENOSPC_TEXT)

    monkeypatch.setattr(io_utils, "open", Full, raising=False)
    with pytest.raises(OSError) as exc:
        atomic_write_text(path, "new\n" * 1000)
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(path)
    assert path.read_text() == "good\n" and _left(tmp_path) == ["report.md"]


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_outputs_get_the_users_umask(tmp_path, mask):
    import xarray as xr

    old = os.umask(mask)
    try:
        atomic_write_json(tmp_path / "summary.json", {"a": 1})
        atomic_write_netcdf(xr.Dataset({"v": (("x",), np.arange(3.0))}), tmp_path / "s.nc")
        ck = Checkpointer(tmp_path / "checkpoint.pkl", 5, "key", resume=True)
        ck.save({"step": 5})
        ck.save({"step": 10})
    finally:
        os.umask(old)
    for name in ("summary.json", "s.nc", "checkpoint.pkl", "checkpoint.pkl.prev"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~mask, name


def test_a_corrupted_scene_summary_is_one_line_naming_it(tmp_path):
    for name, obj in (("targets.json", {"values": {}}), ("fit.json", {}), ("props.json", {})):
        (tmp_path / name).write_text(json.dumps(obj))
    scene = tmp_path / "dem" / "s1"
    scene.mkdir(parents=True)
    summary = scene / "summary.json"
    args = ["report", "--targets", str(tmp_path / "targets.json"), "--fit", str(tmp_path / "fit.json"),
            "--properties", str(tmp_path / "props.json"), "--reference", "config/reference/silicon.yaml",
            "--scenes", str(scene), "--outdir", str(tmp_path / "report")]
    for text, says in (('{"scene": "s1", "kind": ', f"{summary}:1: not valid JSON (Expecting value)"),
                       ("\x00\xff\xfe", f"{summary}: not UTF-8 text (byte 1: invalid start byte), expected a file"),
                       ("[1, 2]", f"{summary}: not a scene summary (expected an object with a 'scene' name)")):
        summary.write_bytes(text.encode("latin-1"))
        proc = _msdem(*args)
        assert proc.returncode == 2 and proc.stderr == f"msdem: error: {says}\n", proc.stderr[-2000:]


@pytest.mark.parametrize("content,says", [(b"", "empty, expected a netCDF file"),
                                          (b"CDF\x01garbage", "no variable (any) in this netCDF file (it has [])"),
                                          (b"\x89HDF\r\n\x1a\n" + bytes(100), "not a readable netCDF file ("),
                                          (b"text, not netCDF\n", "not a readable netCDF file (")])
def test_a_malformed_netcdf_is_one_line_naming_it(tmp_path, content, says):
    nc = tmp_path / "scene.nc"
    nc.write_bytes(content)
    with pytest.raises(InputError, match=f"^{re.escape(f'{nc}: {says}')}") as exc:
        open_netcdf(nc)
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match=rf"^{tmp_path / 'none.nc'}: netCDF file not found$"):
        open_netcdf(tmp_path / "none.nc")
    atomic_write_netcdf(__import__("xarray").Dataset({"strain": (("i",), np.zeros(2))}), nc)
    with pytest.raises(InputError, match=rf"^{nc}: no variable stress_xx in this netCDF file \(it has \['strain'\]\)$"):
        open_netcdf(nc, require=("strain", "stress_xx"))
    with open_netcdf(nc, require=("strain",)) as ds:
        assert ds["strain"].values.tolist() == [0.0, 0.0]


def test_bad_checkpoints_are_named_and_skipped_for_the_previous_one(tmp_path, caplog):
    ck = Checkpointer(tmp_path / "checkpoint.pkl", 5, "key", resume=True)
    ck.save({"step": 5})
    ck.save({"step": 10})
    cases = {b"not a pickle": "unreadable checkpoint (UnpicklingError",
             pickle.dumps([1, 2]): "not a checkpoint (a list, expected a dict",
             pickle.dumps({"key": "key", "state": 3}): "not a checkpoint (a dict, expected a dict"}
    for data, says in cases.items():
        ck.path.write_bytes(data)
        caplog.clear()
        with caplog.at_level(logging.INFO, logger="msdem.dem.checkpoint"):
            assert ck.load() == {"step": 5}
        lines = [r.getMessage() for r in caplog.records]
        assert lines[0].startswith(f"{ck.path}: {says}") and lines[0].endswith("ignored")
        assert lines[1] == f"resuming from {ck.prev} at macro step 5"  # the file it did resume from


def test_checkpoints_store_integers_narrow_and_read_them_back_exactly(tmp_path):
    """The neighbour lists (int64 of a few units) are stored as int8 and read back as int64, equal."""
    rng = np.random.default_rng(0)
    state = {"step": 5, "nbr_j": rng.integers(0, 8, (300, 8, 16)), "shift": rng.integers(-1, 2, (300, 8, 16, 3)),
             "big": np.array([2**40, -3]), "x": rng.random((300, 3)), "f_order": np.asfortranarray(rng.integers(0, 3, (5, 4)))}
    ck = Checkpointer(tmp_path / "checkpoint.pkl", 5, "key", resume=True)
    ck.save(state)
    back = ck.load()
    for k, v in state.items():
        if isinstance(v, np.ndarray):
            assert back[k].dtype == v.dtype and back[k].shape == v.shape and np.array_equal(back[k], v), k
            assert back[k].flags.f_contiguous == v.flags.f_contiguous, k
    plain = len(pickle.dumps({"key": "key", "state": state}, protocol=pickle.HIGHEST_PROTOCOL))
    assert ck.path.stat().st_size < 0.3 * plain  # the int64 arrays dominate: ~1/8 of their bytes


REPORT_FAKE = """#!/usr/bin/env python3
# `msdem report` that writes a report (MSDEM_FAKE_REPORT=ok) or fails in one line, as the real one does
import os, sys
out = sys.argv[sys.argv.index("--outdir") + 1]
if os.environ.get("MSDEM_FAKE_REPORT") != "ok":
    print("msdem: error: results/dem/s1/summary.json:1: not valid JSON (Expecting value)", file=sys.stderr)
    sys.exit(2)
os.makedirs(out, exist_ok=True)
for name, text in (("report.md", "# report " + os.environ["MSDEM_FAKE_RUN"]), ("report_page.html", "<p>"),
                   ("summary.json", "{}"), ("a.png", "png")):
    with open(os.path.join(out, name), "w") as fh:
        fh.write(text)
"""


def test_a_failing_report_job_keeps_the_last_good_report(tmp_path):
    """The repository's report rules under Snakemake, with `msdem` replaced by a fake on PATH (the
    real command's own failure is one line, tested above): a report job that fails leaves
    results/report/last_good/ from the run before, and a later good run replaces it."""
    rules = (ROOT / "workflow" / "rules" / "report.smk").read_text()
    (tmp_path / "workflow" / "rules").mkdir(parents=True)
    (tmp_path / "workflow" / "report").mkdir()
    (tmp_path / "workflow" / "envs").mkdir()
    (tmp_path / "workflow" / "envs" / "none.yaml").write_text("dependencies: []\n")
    (tmp_path / "workflow" / "rules" / "report.smk").write_text(rules)
    for rst in (ROOT / "workflow" / "report").glob("*.rst"):
        shutil.copy(rst, tmp_path / "workflow" / "report" / rst.name)
    inputs = ["results/targets/targets.json", "results/fit/fit.json", "results/properties/best.json",
              "reference.yaml", "results/fit/convergence.png", "results/fit/fit_extras.json", "results/fit/pareto.json",
              "results/dem/s1/summary.json", "results/stability/summary.md", "results/stability/best.tersoff",
              "results/benchmarks/stability.json"]
    (tmp_path / "Snakefile").write_text(textwrap.dedent(f"""
        ENV = "../envs/none.yaml"
        config.update({{"reference": "reference.yaml", "threads": 1, "dem": {{"threads": 1}}}})  # what report.smk reads
        SCENES, CRYSTAL_SCENES = ["s1"], []
        NONLINEAR_REFERENCE, NONLINEAR_DFT = [], []
        rule_benchmarks = []
        scene_dirs = ["results/dem/s1"]
        include: "workflow/rules/report.smk"
        """))
    for k, rel in enumerate(inputs):  # stability.json after best.tersoff: its rule has nothing to do
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x\n")
        os.utime(tmp_path / rel, (1e9 + k, 1e9 + k))
    bindir = tmp_path / "bin"
    bindir.mkdir()
    (bindir / "msdem").write_text(REPORT_FAKE)
    (bindir / "msdem").chmod(0o755)

    def snakemake(run, ok, *extra):
        env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ['PATH']}", "MSDEM_FAKE_RUN": run,
               "MSDEM_FAKE_REPORT": "ok" if ok else "fail"}
        targets = ["results/report/report.md", "results/report/last_good/report.md"]  # as rule all asks
        return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "1", *targets, *extra], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=300)

    first = snakemake("1", True)
    assert first.returncode == 0, first.stderr[-3000:]
    good = tmp_path / "results" / "report" / "last_good"
    assert (good / "report.md").read_text() == "# report 1" and (good / "figures" / "a.png").is_file()
    failed = snakemake("2", False, "--forcerun", "report")
    assert failed.returncode != 0
    assert not (tmp_path / "results" / "report" / "report.md").exists()  # Snakemake removed it before the job
    assert (good / "report.md").read_text() == "# report 1" and (good / "summary.json").read_text() == "{}"
    again = snakemake("3", True)  # the failed job is rerun; the copy follows the new report
    assert again.returncode == 0, again.stderr[-3000:]
    assert (good / "report.md").read_text() == "# report 3", again.stderr[-3000:]
