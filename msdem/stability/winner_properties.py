"""The winner's diamond properties (results/properties/best.json, `msdem stability-properties`) from
the screen's own phonon record, which computed them for Born's criteria: the JSON
`msdem properties <winner> --output` writes (msdem.properties.properties_record), its constants by the
paper's eq. 16 on the numba kernel (Richardson: the exact ones to ~1e-9), without running JAX after the fit."""

from __future__ import annotations

from msdem.errors import InputError
from msdem.stability.records import collect_records


def winner_properties(summary_json, run_paths, output) -> dict:
    """results/properties/best.json from the screen's own record of the winner: the diamond
    properties (`msdem properties`' PROPERTY_KEYS, by eq. 16) its phonon run computed for Born's criteria from
    the .tersoff text that became the winner's potential, so JAX does not run again after the
    screen; the JSON `msdem properties <winner> --output` writes. Refused when the record's
    parameters are not the winner potential's."""
    from msdem.config import load_json
    from msdem.io_utils import atomic_write_json
    from msdem.properties import PROPERTY_KEYS, properties_record
    from msdem.stability import params_dict
    from msdem.tersoff.params import TersoffParams

    summary = load_json(summary_json, "stability summary")
    winner, potential = summary.get("winner"), summary.get("output_potential")
    if not winner or not potential:
        raise InputError(f"{summary_json}: no winner with a copied potential (output_potential): nothing to describe")
    found = [(f, r) for f, r in collect_records(run_paths)
             if r["kind"] == "stability-phonons" and r["candidate"] == winner]
    if len(found) != 1:
        raise InputError(f"{summary_json}: the winner {winner!r} has {len(found)} phonon records among the runs "
                         "given (expected 1)")
    path, rec = found[0]
    props = rec.get("measured", {}).get("diamond_properties")
    if not isinstance(props, dict) or set(props) != set(PROPERTY_KEYS):
        raise InputError(f"{path}: no diamond_properties (a record of an older stability-phonons: rerun it)")
    if rec.get("params") != params_dict(TersoffParams.from_lammps(potential)):
        raise InputError(f"{path}: its parameters are not those of the winner's potential {potential}")
    out = properties_record(props, potential)
    atomic_write_json(output, out)
    return out
