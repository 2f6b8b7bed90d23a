"""The scenes' netCDF outputs, results/dem/<scene>/<scene>.nc: self-contained CF-1.10 files.

Global attributes: `Conventions`, `title` (what the scene is: a shock is a plate driven at finite
amplitude), `institution`, `source`, `history`, `references`, and the scene's settings
(`scene_attributes`: kind, grains, orientation, drive velocity, cells, size, seed, potential file and
its parameters, sample and coupling settings; nested ones as JSON strings). Every variable has
`units` (UDUNITS strings) and `long_name`; every dimension that has a monotonic coordinate has it as
its coordinate variable (`time`, `plane_x`, `frame_time`, `increment`), so `ds.sel(plane_x=x)`
works; the rest are auxiliary coordinates (`strain` on `increment`, `node_x` on `node`).

    >>> ds = open_scene_nc("results/dem/plate/plate.nc")
    >>> ds["plane_velocity"].sel(plane_x=2e-7, method="nearest")
"""

from __future__ import annotations

import dataclasses
import json
from datetime import datetime, timezone

import numpy as np

from msdem.io_utils import atomic_write_netcdf

CONVENTIONS = "CF-1.10"
REFERENCES = ("Symmetry 2021, 13, 219: the multiscale discrete-element method for polycrystalline silicon "
              "this scene implements (msdem, README.md)")
GLOBAL_ATTRS = ("Conventions", "title", "institution", "source", "history", "references")


def scene_title(sc: dict) -> str:
    """What the scene is, from its config entry: the kind, the drive, the grains."""
    from msdem.scenes.spec import is_finite_amplitude

    if sc["grains"] == "single":
        grains = "single crystal, x along [{} {} {}]".format(*(int(c) for c in sc["orientation"]))
    elif sc["grains"] == "voronoi":
        grains = f"polycrystal of Voronoi grains of about {sc['elements_per_grain']:g} elements"
    else:
        grains = "polycrystal, every element a randomly oriented grain"
    if sc["kind"] == "tension":
        mode = "compression" if sc["path"] == "monotonic" and sc["strain_max"] < 0 else "tension"
        return (f"quasi-static uniaxial {mode}, {sc['path']} path to strain {sc['strain_max']:g}, {grains}, "
                "periodic along x")
    v = float(sc["velocity_m_s"])
    if sc["kind"] == "plate" and v > 0 and is_finite_amplitude(sc):
        return f"shock: plate driven into the body at {v:g} m/s, {grains}"
    amplitude = "finite-amplitude " if is_finite_amplitude(sc) else ""
    return f"{amplitude}{sc['kind']} wave driven at {v:g} m/s, {grains}"


def scene_attributes(*, scene: str, sc: dict, dem: dict, seed: int, potential, params) -> dict:
    """The global attributes of a scene's netCDF: CF's and the scene's settings. `sc` the scene's
    entry with its defaults (msdem.scenes.spec.dem_settings), `dem` the dem block, `seed` the
    orientation seed used, `potential` the potential file, `params` its TersoffParams."""
    from msdem import __version__

    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    attrs = {
        "Conventions": CONVENTIONS, "title": scene_title(sc),
        "institution": "msdem (multiscale discrete elements for silicon)",
        "source": f"msdem {__version__} discrete-element scene {scene!r} (msdem.scenes.run) with atomic samples "
                  "of the Tersoff potential",
        "history": f"{stamp} written by msdem {__version__} (msdem dem-scene --scene {scene})",
        "references": REFERENCES,
        "scene": scene, "scene_kind": sc["kind"], "grains": sc["grains"],
        "cells": np.asarray(sc["cells"], np.int32), "size_nm": np.asarray(sc["size_nm"], float),
        "seed": int(seed), "potential_file": str(potential),
        "potential_parameters": json.dumps(dataclasses.asdict(params), sort_keys=True),
        "sample_settings": json.dumps(dem["sample"], sort_keys=True),
        "coupling_mode": dem["coupling"]["mode"], "coupling_settings": json.dumps(dem["coupling"], sort_keys=True),
        "dt_safety": float(dem["dt_safety"] if sc.get("dt_safety") is None else sc["dt_safety"]),
        "dt_limit": sc.get("dt_limit", "altitude"), "backend": dem["backend"],
        "scene_settings": json.dumps({k: v for k, v in sc.items() if k != "priority"}, sort_keys=True),
    }
    if sc["grains"] == "single":
        attrs["orientation"] = np.asarray(sc["orientation"], np.int32)
    if sc["kind"] != "tension":
        attrs["drive_velocity_m_s"] = float(sc["velocity_m_s"])
    return attrs


VARIABLE_ATTRS = {  # of every variable either writer may write
    "increment": {"long_name": "load increment (0 = the unstrained body)", "units": "1"},
    "strain": {"long_name": "applied engineering strain along x", "units": "1"},
    "stress_xx": {"long_name": "volume-averaged stress xx", "units": "GPa"},
    "stress_lateral": {"long_name": "volume-averaged lateral stress (yy+zz)/2", "units": "GPa"},
    "volume_change": {"long_name": "relative volume change V/V0 - 1", "units": "1"},
    "time": {"long_name": "time", "units": "s"},
    "plane_x": {"long_name": "reference x of the node plane", "units": "m"},
    "plane_velocity": {"long_name": "plane-averaged node velocity (drive component)", "units": "m s-1"},
    "frame_time": {"long_name": "snapshot time", "units": "s"},
    "node_x": {"long_name": "reference x of the node", "units": "m"},
    "frame_velocity": {"long_name": "node velocity (drive component) at snapshot", "units": "m s-1"},
    "frame_velocity_xyz": {"long_name": "node velocity (x, y, z) at snapshot", "units": "m s-1"},
    "node_position": {"long_name": "reference position of the node", "units": "m"},
    "tet_node": {"long_name": "node indices of each tetrahedron", "units": "1"},
    "tet_shift": {"long_name": "period shift of each tetrahedron vertex (vertex = node + shift * period)",
                  "units": "1"},
    "period": {"long_name": "box period per direction (0 where not periodic)", "units": "m"},
}


def _set_attrs(ds) -> None:
    for name in ds.variables:
        ds[name].attrs = VARIABLE_ATTRS[name]  # a variable without its entry is a KeyError here, not a file without units


def write_tension_nc(path, res, attrs: dict) -> None:
    """The tension curve of `run_tension` (msdem.scenes.core) as CF netCDF; `attrs` from
    `scene_attributes`."""
    import xarray as xr

    n = len(res["strain"])
    ds = xr.Dataset(
        {"stress_xx": ("increment", np.array(res["stress_xx_GPa"])),
         "stress_lateral": ("increment", np.array(res["stress_lateral_GPa"])),
         "volume_change": ("increment", np.array(res["volume_change"]))},
        coords={"increment": ("increment", np.arange(n, dtype=np.int32)),
                "strain": ("increment", np.array(res["strain"]))},
        attrs={**attrs, "elements": int(res["elements"]), "E_GPa": res["E_GPa"], "nu": res["nu"]})
    _set_attrs(ds)
    atomic_write_netcdf(ds, path)


def write_wave_nc(path, res, attrs: dict) -> None:
    """The plane velocities and snapshot frames of `run_wave` (msdem.scenes.core) as CF netCDF;
    `attrs` from `scene_attributes`."""
    import xarray as xr

    step = max(1, len(res["times_s"]) // 400)
    frames = res["frames"]
    data = {"plane_velocity": (("time", "plane_x"), res["plane_velocity_m_s"][::step])}
    coords = {"time": ("time", res["times_s"][::step]), "plane_x": ("plane_x", np.array(res["plane_x_m"]))}
    if frames:
        data["frame_velocity"] = (("frame_time", "node"), np.array([f["velocity_m_s"] for f in frames]))
        coords["frame_time"] = ("frame_time", np.array([f["time_s"] for f in frames]))
        coords["node_x"] = ("node", np.array(frames[0]["x_m"]))
        data.update(_frame_field_vars(frames, res.get("mesh")))  # xyz: x, y, z (no coordinate: CF's are numeric)
    ds = xr.Dataset(data, coords=coords,
                    attrs={**attrs, "elements": int(res["elements"]), "measured_m_s": res["measured_m_s"]})
    _set_attrs(ds)
    atomic_write_netcdf(ds, path)


def _frame_field_vars(frames, mesh) -> dict:
    """The velocity field on the body at the snapshots (all three components) and the mesh it lives
    on, so the report renders it without the config (msdem/report/fields.py); empty for frames of a
    checkpoint written before the components were kept."""
    if mesh is None or not all("velocity_xyz_m_s" in f for f in frames):
        return {}
    return {"frame_velocity_xyz": (("frame_time", "node", "xyz"),
                                   np.array([f["velocity_xyz_m_s"] for f in frames])),
            "node_position": (("node", "xyz"), np.asarray(mesh.nodes, float)),
            "tet_node": (("element", "vertex"), np.asarray(mesh.tets, np.int32)),
            "tet_shift": (("element", "vertex", "xyz"), np.asarray(mesh.shifts, np.int8)),
            "period": (("xyz",), np.asarray(mesh.period, float))}


def open_scene_nc(path, require=()):
    """A scene's netCDF as an xarray Dataset in memory (use as a context manager), the frames on
    `frame_time` also in a file written before the snapshots had their coordinate (dimension
    `frame`); a missing or malformed file, or one without a variable of `require`, is one InputError
    line naming it (msdem.io_utils.open_netcdf)."""
    from msdem.io_utils import open_netcdf

    ds = open_netcdf(path, "scene netCDF file", require=require)
    if "frame" in ds.dims and "frame_time" in ds.variables:
        ds = ds.swap_dims({"frame": "frame_time"})
    return ds
