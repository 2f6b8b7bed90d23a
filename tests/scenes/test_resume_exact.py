"""A scene resumed from its last checkpoint writes the summary of the uninterrupted run, every value bit for
bit (`msdem regress --exact`: wall times and the resume step aside). benchmarks/soak.py found that the
Cauchy-Born record was not: the monitor's states were not in the checkpoint, so a resumed scene reported
only the states it visited after the resume (cauchy_born_min_frequency_THz of another state)."""

import json

from test_crystal_tension import POTENTIALS, crystal_properties

from msdem.report.regress import compare_exact

SCENE = {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20], "increments": 1, "deform_steps": 2,
         "stabilize_steps": 30, "max_stabilize_steps": 30}  # 3 increments of 32 macro steps


def test_resumed_scene_summary_equals_the_uninterrupted_one(tmp_path, monkeypatch):
    import msdem.scenes.run as run

    props = tmp_path / "props.json"
    props.write_text(json.dumps(crystal_properties(POTENTIALS["paper_table2"])))
    cfg = {"dem": {"seed": 3, "sample": {"cells": 1, "fmax_eV_A": 1e-6}, "scenes": {"t": SCENE}}}
    args = (cfg, "t", POTENTIALS["paper_table2"], tmp_path / "out")
    with monkeypatch.context() as m:  # the first run keeps its checkpoints, as a killed one would
        m.setattr(run._TimedCheckpointer, "clear", lambda self: None)
        first = run.run_scene(*args, checkpoint_every=5, resume=True, properties=props)
    second = run.run_scene(*args, checkpoint_every=5, resume=True, properties=props)
    assert first["resumed_from_step"] == 0 and second["resumed_from_step"] == 95  # the last increment's end
    assert first["cauchy_born"] == "report" and first["cauchy_born_checked_states"] >= 1
    rows, ok = compare_exact(second, first)
    assert ok, rows
