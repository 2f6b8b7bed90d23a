"""One source of defaults: the config schema. Every key is described and has a default; msdem.config
fills them in exactly as Snakemake's validate does; the stages use them; config/README.md lists them."""

import argparse
import copy
import json
import subprocess
import sys

import pytest
import yaml

from msdem.config import (block_settings, config_markdown, defaults, load_config, load_schema, schema_keys,
                          validate)
from msdem.errors import InputError

SCHEMA = "msdem/schemas/config.schema.yaml"
#: keys without a default, and why: a scene's kind, mesh and size have none; the second DFT setting's
#: keys default to the primary setting's (msdem.targets.pyscf_dft.resolve_settings)
NO_DEFAULT = {"dem.scenes.<name>.kind", "dem.scenes.<name>.cells", "dem.scenes.<name>.size_nm",
              "targets.pyscf.convergence.basis", "targets.pyscf.convergence.kmesh",
              "targets.pyscf.convergence.ecut", "targets.pyscf.convergence.mesh"}


def _walk(schema, prefix=""):
    for key, prop in schema.get("properties", {}).items():
        yield f"{prefix}{key}", prop, schema
        yield from _walk(prop, f"{prefix}{key}.")
        extra = prop.get("additionalProperties")
        if isinstance(extra, dict) and extra.get("properties"):
            yield from _walk(extra, f"{prefix}{key}.<name>.")


def test_every_key_has_a_description_and_a_default():
    keys = list(_walk(load_schema("config.schema.yaml")))
    assert len(keys) > 80
    for path, prop, parent in keys:
        assert str(prop.get("description", "")).strip(), f"{path}: no description"
        if path in NO_DEFAULT:
            assert "default" not in prop, path
        else:
            assert "default" in prop, f"{path}: no default"
    # the exemptions are real keys (a renamed key must not silently leave its exemption behind)
    assert NO_DEFAULT <= {p for p, _, _ in keys}
    # every default is itself valid (an empty config validates, with every default filled in)
    full = defaults()
    assert full["dem"]["checkpoint_every"] == 20 and full["stability"]["loss_tolerance_abs"] == 1e-10


@pytest.mark.parametrize("name", ["config/config.yaml", "config/ci.yaml", "config/dft.yaml", "config/dft_ci.yaml"])
def test_load_config_fills_the_defaults_as_snakemake_does(name):
    from snakemake.utils import validate as snakemake_validate

    raw = yaml.safe_load(open(name))
    by_snakemake = copy.deepcopy(raw)
    snakemake_validate(by_snakemake, SCHEMA)
    ours = load_config(name)
    assert ours == by_snakemake
    assert json.dumps(ours) == json.dumps(by_snakemake)  # same keys in the same order
    assert ours != raw  # something was filled in
    for sc in ours["dem"]["scenes"].values():  # inside the scene entries too
        assert {"strain_max", "increments", "velocity_m_s", "ramp_elements", "seed"} <= set(sc)


def test_config_yaml_is_the_schema_defaults_and_the_scenes():
    """One meaning for a config file: it gives what it changes from the schema's defaults. The default
    config/config.yaml changes only the scenes, so a scenes-only file gets its settings exactly."""
    ours = load_config("config/config.yaml")
    assert ours["dem"].pop("scenes")  # the paper's scenes
    full = defaults()
    full["dem"].pop("scenes")
    assert ours == full
    scenes_only = yaml.safe_load(open("config/config.yaml"))
    scenes_only = {"dem": {"scenes": scenes_only["dem"]["scenes"]}}
    validate(scenes_only, "config.schema.yaml", "s.yaml")
    assert scenes_only == load_config("config/config.yaml")


def test_scene_defaults_are_the_documented_values():
    dem = block_settings({"scenes": {"t": {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20]},
                                     "p": {"kind": "plate", "cells": [8, 2, 2], "size_nm": [80, 20, 20],
                                           "ramp_elements": 6}}}, "dem")
    t, p = dem["scenes"]["t"], dem["scenes"]["p"]
    assert (t["strain_max"], t["increments"], t["deform_steps"], t["stabilize_steps"], t["damping"]) == \
        (1e-3, 2, 2, 0, 0.2)
    assert (t["max_stabilize_steps"], t["residual_force_rel"], t["kinetic_energy_rel"]) == (5000, 1e-3, 1e-6)
    assert (p["velocity_m_s"], p["travel_fraction"], p["ramp_elements"], p["seed"]) == (1.0, 0.75, 6, None)
    assert dem["sample"] == {"cells": 1, "fmax_eV_A": 1e-4, "skin_A": 0.5, "predict": True, "fmax_rel": 1e-3,
                             "fmax_floor_eV_A": 1e-8, "perturb_A": 0.0, "cutoff_zone_max_bonds": 0,
                             "cauchy_born": "report", "cauchy_born_max_states": 128, "temperature_K": 0.0,
                             "thermal": {"dt_fs": 1.0, "damping_fs": 100.0, "equilibration_ps": 2.0, "window_ps": 0.5,
                                         "record_every": 5, "max_blocks": 10, "skin_A": 1.0, "lattice_ps": 10.0,
                                         "lattice_rel_tol": 5e-5, "max_noise_to_signal": 0.25, "constants_ps": 10.0,
                                         "constants_strain": 0.01}}
    assert (t["temperature_K"], t["sample_cells"]) == (None, None)
    assert dem["coupling"] == {"mode": "full", "tol": 1e-4, "error_rel": 1e-3, "tangent_max_strain": 1e-3}
    assert (dem["seed"], dem["dt_safety"], dem["backend"]) == (1, 0.5, "cpu")


def test_user_values_win_and_partial_blocks_keep_the_other_defaults():
    fit = block_settings({"fixed": {"c": 1.0e5}, "weights": {"B": 2.0}}, "fit")
    assert fit["fixed"] == {"c": 1.0e5, "R": 2.85, "D": 0.15, "m": 1.0, "gamma": 1.0}
    assert fit["weights"]["B"] == 2.0 and fit["weights"]["C44"] == 1.0
    assert fit["bounds"]["A"] == [100.0, 2.0e4] and fit["compare"] == {"max_evaluations": 2000, "start": 0}


def test_a_given_fft_mesh_makes_the_cutoff_default_null():
    assert block_settings({}, "targets.pyscf")["ecut"] == 40.0
    with_mesh = block_settings({"mesh": [9, 9, 9]}, "targets.pyscf")
    assert with_mesh["ecut"] is None and with_mesh["mesh"] == [9, 9, 9]
    both = block_settings({"mesh": [9, 9, 9], "ecut": 30.0}, "targets.pyscf")
    assert both["ecut"] == 30.0  # kept, so resolve_settings can refuse "give ecut or mesh, not both"


def test_invalid_values_are_rejected_with_the_key_named():
    with pytest.raises(InputError, match=r"^dem.scenes.t.increments: 0 is less than the minimum of 1$"):
        block_settings({"scenes": {"t": {"kind": "tension", "cells": [1, 1, 1], "size_nm": [1, 1, 1],
                                         "increments": 0}}}, "dem")
    with pytest.raises(InputError, match=r"^c.yaml: dem.checkpoint_every: -1 is less than the minimum of 0$"):
        validate({"dem": {"checkpoint_every": -1}}, "config.schema.yaml", "c.yaml")
    with pytest.raises(InputError, match="stability.loss_tolerance: -0.1 is less than the minimum of 0"):
        validate({"stability": {"loss_tolerance": -0.1}}, "config.schema.yaml", "c.yaml")


def test_config_readme_is_generated_from_the_schema_and_lists_every_key():
    text = open("config/README.md").read()
    assert text == config_markdown(), "config/README.md is stale: run `msdem config-docs`"
    for key in schema_keys():
        assert f"| `{key}` |" in text, key
    assert "| `dem.checkpoint_every` | `20` |" in text and "| `dem.scenes.<name>.kind` | required |" in text


def test_effective_config_command_equals_load_config(tmp_path):
    raw = yaml.safe_load(open("config/ci.yaml"))
    raw["fit_chunks"] = 4
    out = tmp_path / "effective.yaml"
    proc = subprocess.run([sys.executable, "-m", "msdem.cli", "effective-config", "--config-json", json.dumps(raw),
                           "--drop", "fit_chunks", "--output", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    written = yaml.safe_load(out.read_text())
    expected = load_config("config/ci.yaml")
    expected.pop("fit_chunks")
    assert written == expected and "fit_chunks" not in written
    bad = subprocess.run([sys.executable, "-m", "msdem.cli", "effective-config", "--config-json",
                          json.dumps({**raw, "threads": 0}), "--output", str(tmp_path / "bad.yaml")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "config: threads: 0 is less than the minimum of 1" in bad.stderr
    assert not (tmp_path / "bad.yaml").exists()


def test_stages_take_their_settings_from_the_schema():
    from msdem.fit.run import fit_settings, loss_spec
    from msdem.scenes.spec import dem_settings

    full = defaults()
    assert dem_settings({}) == full["dem"]
    assert fit_settings({}) == full["fit"]
    spec = loss_spec({"a0": 5.431}, fit_settings({}))
    assert spec["weights"] == full["fit"]["weights"] and spec["base"].gamma == 1.0 and spec["base"].R == 2.85
    assert spec["bounds"]["c"] == (0.1, 2.0e5)


# ---- the command line: a flag that mirrors a config key defaults to the schema's value ----------------------------
#: (command, flag) -> the config key whose value the flag gives (msdem.config.add_setting registers it)
MIRRORS = {
    ("stability-md", "--steps"): "stability.steps",
    ("stability-md", "--temperature"): "stability.temperature",
    ("stability-md", "--seed"): "stability.seed",
    ("stability-md", "--thermalize-fraction"): "stability.thermalize_fraction",
    ("transferability", "--reference"): "fit.manifold.reference",
    ("transferability", "--nonlinear-reference"): "fit.manifold.nonlinear_reference",
    ("transferability", "--dft-sign-rule"): "stability.dft_sign_rule",
    ("stability-select", "--loss-tolerance"): "stability.loss_tolerance",
    ("stability-select", "--loss-tolerance-abs"): "stability.loss_tolerance_abs",
    ("stability-select", "--lazy"): "stability.lazy",
    ("stability-next", "--loss-tolerance"): "stability.loss_tolerance",
    ("stability-next", "--loss-tolerance-abs"): "stability.loss_tolerance_abs",
    ("polytype-references", "--kmesh"): "polytype_references.kmesh",
    ("polytype-references", "--sigma"): "polytype_references.sigma_Ha",
    ("polytype-references", "--k-tol"): "polytype_references.k_tol_eV",
    ("polytype-references", "--volumes"): "polytype_references.volumes",
    ("polytype-references", "--volume-strain"): "polytype_references.volume_strain",
    ("nonlinear-references", "--kmesh"): "nonlinear_references.kmesh",
    ("nonlinear-references", "--kmesh-fine"): "nonlinear_references.kmesh_fine",
    ("nonlinear-references", "--toec-kmesh"): "nonlinear_references.toec_kmesh",
    ("nonlinear-references", "--toec-kmesh-fine"): "nonlinear_references.toec_kmesh_fine",
    ("nonlinear-references", "--parts"): "nonlinear_references.parts",
    ("nonlinear-references", "--steps"): "nonlinear_references.steps",
    ("nonlinear-references", "--shift"): "nonlinear_references.shift_A",
    ("nonlinear-references", "--conv-tol-grad"): "nonlinear_references.conv_tol_grad",
    ("nonlinear-references", "--volumes"): "nonlinear_references.volumes",
    ("nonlinear-references", "--volume-strain"): "nonlinear_references.volume_strain",
    ("nonlinear-references", "--a-guess"): "nonlinear_references.a_guess_A",
    ("nonlinear-references", "--bulk-guess"): "nonlinear_references.bulk_guess_GPa",
    ("nonlinear-references", "--p-tol"): "nonlinear_references.p_tol_GPa",
    ("nonlinear-references", "--strains"): "nonlinear_references.strains",
    ("nonlinear-references", "--curve-check-strains"): "nonlinear_references.curve_check_strains",
    ("nonlinear-references", "--k-tol"): "nonlinear_references.k_tol_GPa",
    ("nonlinear-references", "--k-tol-b-prime"): "nonlinear_references.k_tol_B_prime",
    ("nonlinear-references", "--k-tol-curve"): "nonlinear_references.k_tol_curve_GPa",
    ("nonlinear-references", "--experiment"): "nonlinear_references.experiment",
    ("dem-scene", "--seed"): "dem.scenes.<name>.seed",  # null: dem.seed + the scene's index
}
#: flags named like a config key that are not that key, and why
NOT_MIRRORS = {
    ("regress", "--exact"): "a mode of the comparison (every value bit for bit, for soak and resume runs), not a setting",
    ("fit", "--threads"): "execution: Snakemake's {threads} (None: the config's fit.workers), not a setting",
    ("fit-starts", "--threads"): "execution: Snakemake's {threads} (None: the config's fit.workers)",
    ("dem-scene", "--threads"): "execution: Snakemake's {threads} (None: the config's dem.threads)",
    ("dem-compile", "--threads"): "execution: Snakemake's {threads}",
    ("report", "--threads"): "execution: Snakemake's {threads} (processes drawing the figures; the same files)",
    ("stability-md", "--cells"): "the MD cube's edge in unit cells, not the DEM sample's dem.sample.cells",
    ("stability-phonons", "--points"): "q-points per band segment, not fit.pareto.points",
    ("stability-phonons", "--mesh"): "the phonon q-mesh, not the DFT FFT mesh targets.pyscf.mesh",
    ("properties", "--a"): "the lattice constant to evaluate at (None: a0), not targets.pyscf.a_guess",
    ("sample-stress", "--a"): "one sample's lattice constant (None: a0), not targets.pyscf.a_guess",
    ("sample-stress", "--cells"): "one standalone sample's size, not the DEM's dem.sample.cells",
    ("sample-stress", "--temperature"): "one sample's temperature (0 K), not the MD screen's stability.temperature",
    ("stability-md", "--dt-fs"): "the screen's LAMMPS MD time step, not the DEM's thermal samples' dem.sample.thermal.dt_fs",
    ("sample-stress", "--dt-fs"): "one standalone thermal sample's MD step, not the DEM's dem.sample.thermal.dt_fs",
    ("sample-stress", "--damping-fs"): "one standalone thermal sample's damping, not dem.sample.thermal.damping_fs",
    ("sample-stress", "--equilibration-ps"): "one standalone thermal sample's equilibration (a longer default for "
    "one converged stress), not the DEM samples' dem.sample.thermal.equilibration_ps",
    ("sample-stress", "--fmax"): "one standalone sample's tolerance, not the DEM's dem.sample.fmax_eV_A",
    ("sample-stress", "--seed"): "one thermal sample's thermostat stream, not the DEM's dem.seed",
}
#: mirrors whose default is still None = "the config's value" (the command requires --config): not yet
#: registered through add_setting (msdem/scenes/cli.py); the test holds them to exactly that
CONFIG_NONE = {("dem-scene", "--checkpoint-every"): "dem.checkpoint_every"}


def _commands(ap):
    sub = next(a for a in ap._actions if a.dest == "command")
    seen = set()
    for name, parser in sub.choices.items():
        if id(parser) not in seen:  # an alias (dem for dem-scene) is the same parser
            seen.add(id(parser))
            yield name, parser


def _setting_like(action) -> bool:
    """A flag whose value is a number or a switch: what a config setting is (files are not)."""
    return action.type in (int, float) or isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction,
                                                              argparse.BooleanOptionalAction))


def _named_like_a_key(flag: str, keys) -> bool:
    name = flag.lstrip("-").replace("-", "_")
    return any(k.split(".")[-1] == name or k.split(".")[-1].startswith(name + "_") for k in keys)


def cli_default_mismatches(ap, mirrors=MIRRORS) -> list[str]:
    """Every way the parser's defaults can part from the schema's, as one line each (empty: none)."""
    from msdem.config import schema_default

    keys, found, out = schema_keys(), set(), []
    for command, parser in _commands(ap):
        settings = getattr(parser, "settings", {})
        for action in parser._actions:
            flags = [f for f in action.option_strings if f.startswith("--")]  # --lazy/--no-lazy: one action
            listed = [f for f in flags if (command, f) in mirrors or (command, f) in CONFIG_NONE]
            for flag in listed[:1] or flags[:1]:
                where = (command, flag)
                if where in mirrors:
                    found.add(where)
                    key = mirrors[where]
                    if action.default != schema_default(key) or type(action.default) is not type(schema_default(key)):
                        out.append(f"{command} {flag}: default {action.default!r}, schema {key}: {schema_default(key)!r}")
                    if settings.get(action.dest, key) != key:
                        out.append(f"{command} {flag}: registered as {settings[action.dest]}, mirrors {key}")
                    if action.dest not in settings and where != ("dem-scene", "--seed"):
                        out.append(f"{command} {flag}: not registered with msdem.config.add_setting (no --config)")
                elif where in CONFIG_NONE:
                    found.add(where)
                    if action.default is not None or not any(a.required for a in parser._actions
                                                             if "--config" in a.option_strings):
                        out.append(f"{command} {flag}: default {action.default!r}: None (the config's) expected")
                elif action.dest in settings:
                    out.append(f"{command} {flag}: mirrors {settings[action.dest]} but is not in MIRRORS")
                elif _setting_like(action) and _named_like_a_key(flag, keys) \
                        and where not in NOT_MIRRORS:
                    out.append(f"{command} {flag}: named like a config key: add it to MIRRORS (or NOT_MIRRORS, why)")
    out += [f"{c} {f}: in the table, not in the parser" for c, f in (set(mirrors) | set(CONFIG_NONE)) - found]
    return out


def test_every_cli_default_equals_the_schemas():
    from msdem.cli import build_parser

    assert cli_default_mismatches(build_parser()) == []
    assert set(NOT_MIRRORS) <= {(c, f) for c, p in _commands(build_parser()) for a in p._actions
                                for f in a.option_strings}


def _typed_default(ap):  # someone types the old default back into `msdem stability-select`
    dict(_commands(ap))["stability-select"].set_defaults(loss_tolerance=0.10)


def _plain_flag(ap):  # a new setting added with add_argument and a default of its own
    sub = next(a for a in ap._actions if a.dest == "command")
    sub.add_parser("stability-new").add_argument("--loss-tolerance-abs", type=float, default=0.0)


def _wrong_key(ap):
    return {**MIRRORS, ("stability-md", "--steps"): "stability.candidates"}


@pytest.mark.parametrize("spoil, expected", [
    (_typed_default, "stability-select --loss-tolerance: default 0.1, schema stability.loss_tolerance: 0.0"),
    (_plain_flag, "stability-new --loss-tolerance-abs: named like a config key"),
    (_wrong_key, "stability-md --steps: default 10000, schema stability.candidates: 2"),
])
def test_the_defaults_check_fails_on_a_different_default(spoil, expected):
    from msdem.cli import build_parser

    ap = build_parser()
    mirrors = spoil(ap) or MIRRORS
    found = cli_default_mismatches(ap, mirrors)
    assert any(line.startswith(expected) for line in found), found


def test_config_gives_the_settings_and_a_flag_wins(tmp_path):
    from msdem.cli import build_parser, with_config

    (tmp_path / "c.yaml").write_text("stability: {loss_tolerance: 0.25, lazy: false, steps: 500}\n")
    base = ["stability-select", "--candidates", "c.json", "--runs", "r", "--output-potential", "b.tersoff",
            "--summary", "s.json"]
    for argv, expected in ((base, (0.0, 1e-10, True)),
                           (base + ["--config", str(tmp_path / "c.yaml")], (0.25, 1e-10, False)),
                           (base + ["--config", str(tmp_path / "c.yaml"), "--loss-tolerance", "0.5", "--lazy"],
                            (0.5, 1e-10, True))):
        ap = build_parser()
        args = with_config(ap, argv, ap.parse_args(argv))
        assert (args.loss_tolerance, args.loss_tolerance_abs, args.lazy) == expected, argv
    ap = build_parser()
    argv = ["stability-md", "p.tersoff", "--bc", "xyz", "--output", "o.json", "--config", str(tmp_path / "c.yaml"),
            "--temperature", "1500"]
    args = with_config(ap, argv, ap.parse_args(argv))
    assert (args.steps, args.temperature, args.seed, args.thermalize_fraction) == (500, 1500.0, 1, 0.2)


def test_library_settings_have_no_defaults_of_their_own():
    """The functions the commands call take their settings keyword-only, without defaults."""
    import inspect

    from msdem.fit.compare import compare_optimizers
    from msdem.fit.manifold import manifold_descent
    from msdem.fit.multistart import multistart, run_start_block, select_candidates
    from msdem.fit.pareto import pareto_front
    from msdem.stability.rule import decide, evaluate
    from msdem.stability.select import next_step, select

    for fn, names in ((evaluate, ("rel_tol", "abs_tol", "lazy")), (select, ("rel_tol", "abs_tol", "lazy")),
                      (next_step, ("rel_tol", "abs_tol")), (decide, ("rel_tol", "abs_tol")),
                      (multistart, ("keep", "distinct_tol", "max_iter", "workers", "exact_below")),
                      (run_start_block, ("max_iter", "workers")),
                      (select_candidates, ("keep", "distinct_tol", "exact_below")),
                      (manifold_descent, ("max_iter",)), (pareto_front, ("max_iter",)),
                      (compare_optimizers, ("max_evaluations",))):
        params = inspect.signature(fn).parameters
        for name in names:
            assert params[name].kind is inspect.Parameter.KEYWORD_ONLY, (fn.__name__, name)
            assert params[name].default is inspect.Parameter.empty, (fn.__name__, name)
