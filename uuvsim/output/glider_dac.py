"""A run's gliders as IOOS Glider DAC profiles: one NetCDF file per dive and per climb.

The U.S. IOOS National Glider Data Assembly Center takes glider data as one file per profile in
its NetCDF format (version 3.0: ``IOOS_Glider_NetCDF_v3.0-qartod``), which its checker
(``compliance-checker --test gliderdac``, from cc-plugin-glider) validates. :func:`export_run`
cuts each glider's log into profiles — maximal runs of samples with the depth going one way,
over at least :data:`MIN_PROFILE_RANGE_M` — and writes each in that format, so a simulated fleet
goes through the same pipelines as real glider data.

What is in a file, and from where:

- ``time``, ``lat``, ``lon``: the simulated truth at each formation sample (the DAC's are the
  glider's interpolated fixes);
- ``pressure``: from the simulated pressure sensor's depth (``meas_depth``; the truth where it
  gave none), hydrostatic in the simulated water; ``depth``: the sensor's depth;
- ``density``: the simulated water's (1025 kg/m³ in the tank; the logged TEOS-10 density at
  the glider in a run with an ``[ocean]``, pressure then TEOS-10's);
- ``temperature``, ``conductivity``, ``salinity``: fill values — uuvsim simulates no CTD;
- ``u``, ``v`` (depth-averaged current): fill values — the log holds no current estimate;
- every ``*_qc`` flag: 0, "no_qc_performed".
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from uuvsim.errors import UserError
from uuvsim.plant.hydrodynamics import GRAVITY, RHO_SEAWATER

MIN_PROFILE_RANGE_M = 2.0  #: depth a profile must span
MIN_PROFILE_POINTS = 3  #: samples a profile must hold
FILL = -999.0
QC_FILL = np.int8(-127)
QC_MEANINGS = (
    "no_qc_performed good_data probably_good_data bad_data_that_are_potentially_correctable "
    "bad_data value_changed not_used not_used interpolated_value missing_value"
)
FORMAT_VERSION = "IOOS_Glider_NetCDF_v3.0-qartod.nc"
EPOCH = "seconds since 1970-01-01T00:00:00Z"
PLATFORM_TYPES = {"slocum": "Slocum Glider"}  #: the DAC's platform_type of each vehicle model


def profiles(depth: np.ndarray) -> list[tuple[int, int, str]]:
    """The dives and climbs in a depth series: ``(first, last + 1, "dive" | "climb")``.

    A profile is a maximal run of samples over which the depth only increases (a dive) or only
    decreases (a climb); the sample at a turn belongs to both profiles that meet there. Runs
    spanning less than :data:`MIN_PROFILE_RANGE_M` or holding fewer than
    :data:`MIN_PROFILE_POINTS` samples (a glider at the surface, a stopped one) are no profile.

    Examples
    --------
    >>> profiles(np.array([10.0, 14.0, 18.0, 22.0, 19.0, 15.0, 11.0]))
    [(0, 4, 'dive'), (3, 7, 'climb')]
    """
    d = np.asarray(depth, float)
    step = np.sign(np.diff(d))
    out, start = [], 0
    for k in range(1, len(step) + 1):
        if k == len(step) or step[k] != step[start] or not np.isfinite(d[k + 1]):
            stop = k + 1
            span = d[start:stop]
            if (
                step[start] != 0
                and stop - start >= MIN_PROFILE_POINTS
                and np.all(np.isfinite(span))
                and abs(span[-1] - span[0]) >= MIN_PROFILE_RANGE_M
            ):
                out.append((start, stop, "dive" if step[start] > 0 else "climb"))
            start = k
    return out


def export_run(run_dir: str | Path, out: str | Path) -> list[Path]:
    """Write every profile of every glider of a run as an IOOS Glider DAC file.

    Parameters
    ----------
    run_dir : str or Path
        A folder written by ``uuvsim run`` (its ``trajectory.nc``).
    out : str or Path
        Folder for the files, ``<glider>-<YYYYmmddTHHMMSS>.nc``, one per profile.

    Returns
    -------
    list of Path
        The files written, by glider and time.

    Raises
    ------
    UserError
        If the run's log is missing or not a uuvsim log, or holds no profile.
    """
    import xarray as xr

    log = Path(run_dir) / "trajectory.nc"
    try:
        ds = xr.open_dataset(log, decode_times=False)
    except FileNotFoundError:
        raise UserError(f"{log}: not found; expected the folder of a 'uuvsim run'") from None
    except (OSError, ValueError) as err:  # xarray's message runs over lines: its first says it
        why = str(err).splitlines()[0].split(". ")[0]
        raise UserError(f"{log}: expected a uuvsim NetCDF log: {why}") from None
    with ds:
        missing = [v for v in ("time", "latitude", "longitude", "depth") if v not in ds.variables]
        if missing:
            raise UserError(f"{log}: {missing[0]}: expected a uuvsim log (with latitude etc.)")
        written = []
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        seconds = _epoch_seconds(ds["time"])
        for i, name in enumerate(np.asarray(ds["vehicle_name"].values).astype(str)):
            depth = ds["depth"].values[:, i]
            sensed = ds["meas_depth"].values[:, i] if "meas_depth" in ds else depth
            sensed = np.where(np.isfinite(sensed), sensed, depth)
            number = 0
            for first, stop, _ in profiles(depth):
                number += 1
                cut = slice(first, stop)
                path = out / f"{name}-{_stamp(seconds[first])}.nc"
                profile = Profile(
                    name,
                    number,
                    f"{name}-{_stamp(seconds[0])[:13]}",
                    seconds[cut],
                    ds["latitude"].values[cut, i],
                    ds["longitude"].values[cut, i],
                    sensed[cut],
                    ds["density"].values[cut, i] if "density" in ds else None,
                )
                _write_profile(path, ds.attrs, profile)
                written.append(path)
    if not written:
        raise UserError(
            f"{log}: depth: expected dives or climbs of at least {MIN_PROFILE_RANGE_M} m (a "
            "kinematic run holds its depth; export a MuJoCo run)"
        )
    return written


def _epoch_seconds(time_var) -> np.ndarray:
    """The log's time as seconds since 1970 (its units are seconds since the mission start)."""
    units = time_var.attrs.get("units", "")
    origin = units.removeprefix("seconds since ").strip()
    try:
        start = datetime.fromisoformat(origin.replace("Z", "+00:00"))
    except ValueError:
        raise UserError(f"time: units {units!r}: expected 'seconds since <ISO time>'") from None
    return start.timestamp() + np.asarray(time_var.values, float)


def _stamp(seconds: float) -> str:
    return datetime.fromtimestamp(float(seconds), UTC).strftime("%Y%m%dT%H%M%S")


@dataclass(frozen=True)
class Profile:
    """One dive or climb of one glider: what a DAC file holds (time in seconds since 1970)."""

    glider: str
    number: int  #: 1, 2, ... along the glider's trajectory
    trajectory: str  #: the deployment's name, the same in all the glider's files
    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    depth: np.ndarray
    density: np.ndarray | None = None  #: kg/m^3 at the glider, from a stratified run's log


def _write_profile(path: Path, attrs: dict, profile: Profile) -> None:
    """One profile in the DAC's format (netCDF4 directly: its types are the format's)."""
    import netCDF4

    tmp = path.with_suffix(".nc.part")
    with netCDF4.Dataset(tmp, "w", format="NETCDF4_CLASSIC") as nc:
        nc.createDimension("time", len(profile.t))
        nc.createDimension("traj_strlen", len(profile.trajectory))
        _write_trajectory(nc, profile.trajectory)
        for name, (values, var_attrs) in _series(profile).items():
            fill = {} if name == "time" else {"fill_value": FILL}
            var = nc.createVariable(name, "f8", ("time",), **fill)
            var.setncatts({**var_attrs, "ancillary_variables": f"{name}_qc"})
            var[:] = FILL if values is None else np.asarray(values, float)
            _qc(nc, name, ("time",), var_attrs["standard_name"])
        for name, (value, var_attrs) in _profile_scalars(profile).items():
            var = nc.createVariable(name, "f8", (), fill_value=FILL)
            var.setncatts({k: v for k, v in var_attrs.items() if k != "ancillary_variables"})
            var.assignValue(FILL if value is None else float(value))
            _qc(nc, name, (), var_attrs["standard_name"])
        _write_profile_id(nc, profile.number)
        _containers(nc, attrs, profile.glider)
        nc.setncatts(_global_attributes(attrs, profile))
    tmp.replace(path)


def _write_trajectory(nc, trajectory: str) -> None:
    """The deployment's name, as the DAC's character array."""
    import netCDF4

    traj = nc.createVariable("trajectory", "S1", ("traj_strlen",))
    traj.setncatts(
        {
            "cf_role": "trajectory_id",
            "comment": "A trajectory is a single deployment of a glider and may span "
            "multiple data files.",
            "long_name": "Trajectory/Deployment Name",
        }
    )
    traj[:] = netCDF4.stringtochar(np.array([trajectory], f"S{len(trajectory)}"))


def _series(profile: Profile) -> dict:
    """The profile's variables along ``time``: (values or None for fill, attributes)."""
    t, lat, lon, depth = profile.t, profile.lat, profile.lon, profile.depth
    if profile.density is None:  # dbar: hydrostatic in the constant-density tank
        pressure, density = RHO_SEAWATER * GRAVITY * depth / 1e4, np.full(len(t), RHO_SEAWATER)
    else:  # a stratified run: TEOS-10's sea pressure, the density logged at the glider
        import gsw

        pressure, density = gsw.p_from_z(-depth, lat), profile.density
    return {
        "time": (t, _time_attrs("Time", "measured", "time at each sample")),
        "lat": (lat, _position("lat", "Latitude", "latitude", "degrees_north", 90.0)),
        "lon": (lon, _position("lon", "Longitude", "longitude", "degrees_east", 180.0)),
        "pressure": (pressure, _ctd("Pressure", "sea_water_pressure", "dbar", 0, 2000)),
        "depth": (depth, _ctd("Depth", "depth", "m", 0, 2000, "calculated")),
        "temperature": (
            None,
            _ctd("Temperature", "sea_water_temperature", "Celsius", -5, 40),
        ),
        "conductivity": (
            None,
            _ctd("Conductivity", "sea_water_electrical_conductivity", "S m-1", 0, 10),
        ),
        "salinity": (
            None,
            _ctd("Salinity", "sea_water_practical_salinity", "1", 0, 40, "calculated"),
        ),
        "density": (
            density,
            _ctd("Density", "sea_water_density", "kg m-3", 1015, 1040, "calculated"),
        ),
    }


def _profile_scalars(profile: Profile) -> dict:
    """The profile's scalar variables: its centre in time and space, and the (unknown) current."""
    t, lat, lon = profile.t, profile.lat, profile.lon
    middle = len(t) // 2
    return {
        "profile_time": (
            t[middle],
            _time_attrs("Profile Center Time", "calculated", "mid-point of the profile"),
        ),
        "profile_lat": (
            lat[middle],
            _position(
                "profile_lat",
                "Profile Center Latitude",
                "latitude",
                "degrees_north",
                90.0,
                "calculated",
            ),
        ),
        "profile_lon": (
            lon[middle],
            _position(
                "profile_lon",
                "Profile Center Longitude",
                "longitude",
                "degrees_east",
                180.0,
                "calculated",
            ),
        ),
        "time_uv": (None, _time_attrs("Depth-Averaged Time", "calculated", CURRENT_NOTE)),
        "lat_uv": (
            None,
            _position(
                "lat_uv",
                "Depth-Averaged Latitude",
                "latitude",
                "degrees_north",
                90.0,
                "calculated",
            ),
        ),
        "lon_uv": (
            None,
            _position(
                "lon_uv",
                "Depth-Averaged Longitude",
                "longitude",
                "degrees_east",
                180.0,
                "calculated",
            ),
        ),
        "u": (None, _current("Eastward", "eastward_sea_water_velocity")),
        "v": (None, _current("Northward", "northward_sea_water_velocity")),
    }


def _write_profile_id(nc, number: int) -> None:
    """The profile's sequential number within the trajectory."""
    pid = nc.createVariable("profile_id", "i4", (), fill_value=np.int32(-999))
    pid.setncatts(
        {
            "comment": "Sequential profile number within the trajectory",
            "long_name": "Profile ID",
            "valid_min": np.int32(1),
            "valid_max": np.int32(2147483647),
        }
    )
    pid.assignValue(np.int32(number))


CURRENT_NOTE = "The depth-averaged current is not estimated in this simulated profile (fill value)."


def _time_attrs(long_name, observation, comment):
    return {
        "calendar": "gregorian",
        "comment": comment,
        "long_name": long_name,
        "observation_type": observation,
        "standard_name": "time",
        "units": EPOCH,
        "platform": "platform",
    }


def _position(name, long_name, standard, units, limit, observation="measured"):
    return {
        "comment": "simulated true position" if observation == "measured" else "mid-point",
        "coordinate_reference_frame": "urn:ogc:crs:EPSG::4326",
        "long_name": long_name,
        "observation_type": observation,
        "platform": "platform",
        "reference": "WGS84",
        "standard_name": standard,
        "units": units,
        "valid_max": limit,
        "valid_min": -limit,
    }


def _ctd(long_name, standard, units, low, high, observation="measured"):
    simulated = long_name in ("Pressure", "Depth", "Density")
    if long_name in ("Pressure", "Depth"):
        quality = "as the scenario's sensors.depth_sigma_m (simulated pressure sensor)"
    elif simulated:
        quality = "exact: the simulated water's density"
    else:
        quality = "not applicable: not simulated"
    attrs = {
        "accuracy": quality,
        "comment": "simulated by uuvsim"
        if simulated
        else "not simulated: uuvsim's gliders carry no CTD (fill values)",
        "instrument": "instrument_ctd",
        "long_name": long_name,
        "observation_type": observation,
        "platform": "platform",
        "precision": quality,
        "resolution": quality,
        "standard_name": standard,
        "units": units,
        "valid_max": float(high),
        "valid_min": float(low),
    }
    if long_name in ("Pressure", "Depth"):
        attrs.update({"positive": "down", "reference_datum": "sea-surface"})
    return attrs


def _current(direction, standard):
    return {
        "comment": CURRENT_NOTE,
        "long_name": f"Depth-Averaged {direction} Sea Water Velocity",
        "observation_type": "calculated",
        "platform": "platform",
        "standard_name": standard,
        "units": "m s-1",
        "valid_max": 10.0,
        "valid_min": -10.0,
    }


def _qc(nc, name, dims, standard):
    """``<name>_qc``: the IOOS flags, all 0 (no QC was performed on simulated data)."""
    var = nc.createVariable(f"{name}_qc", "i1", dims, fill_value=QC_FILL)
    var.setncatts(
        {
            "flag_meanings": QC_MEANINGS,
            "flag_values": np.arange(10, dtype=np.int8),
            "long_name": f"{name} Quality Flag",
            "standard_name": f"{standard} status_flag",
            "valid_max": np.int8(9),
            "valid_min": np.int8(0),
        }
    )
    var[...] = 0


def _containers(nc, attrs, glider):
    platform = nc.createVariable("platform", "i4", (), fill_value=np.int32(-999))
    platform.setncatts(
        {
            "comment": f"simulated glider {glider}",
            "id": glider,
            "instrument": "instrument_ctd",
            "long_name": f"{attrs.get('platform', 'simulated glider')}: {glider}",
            "type": "platform",
            "wmo_id": str(attrs.get("wmo_id", "")) or "none",
        }
    )
    ctd = nc.createVariable("instrument_ctd", "i4", (), fill_value=np.int32(-999))
    ctd.setncatts(
        {
            "calibration_date": "not applicable: simulated",
            "calibration_report": "not applicable: simulated",
            "comment": "none: uuvsim simulates no CTD; pressure from its pressure sensor",
            "factory_calibrated": "not applicable: simulated",
            "long_name": "simulated pressure sensor",
            "make_model": "uuvsim simulated sensors",
            "platform": "platform",
            "serial_number": "not applicable: simulated",
            "type": "platform",
        }
    )


def _global_attributes(attrs: dict, profile: Profile) -> dict:
    """The DAC's global attributes: the run's ACDD ones, with this profile's coverage."""
    glider, number, trajectory = profile.glider, profile.number, profile.trajectory
    t, lat, lon, depth = profile.t, profile.lat, profile.lon, profile.depth
    keep = (
        "comment contributor_name contributor_role creator_email creator_name creator_url "
        "date_created date_issued date_modified history institution keywords keywords_vocabulary "
        "license metadata_link naming_authority processing_level project publisher_email "
        "publisher_name publisher_url references source standard_name_vocabulary summary "
        "sea_name wmo_id ioos_regional_association"
    ).split()
    out = {k: attrs[k] for k in keep if k in attrs}
    start, end = (datetime.fromtimestamp(float(s), UTC) for s in (t[0], t[-1]))
    out.update(
        {
            "Conventions": "CF-1.6, Unidata Dataset Discovery v1.0",
            "Metadata_Conventions": "CF-1.6, Unidata Dataset Discovery v1.0",
            "format_version": FORMAT_VERSION,
            "title": f"{attrs.get('title', 'uuvsim run')}: {glider}, profile {number}",
            "id": f"{glider}-{_stamp(t[0])}",
            "platform_type": PLATFORM_TYPES.get(str(attrs.get("vehicle_model", "slocum")), ""),
            "deployment_id": trajectory,
            "cdm_data_type": "Profile",
            "featureType": "profile",
            "geospatial_lat_min": float(np.min(lat)),
            "geospatial_lat_max": float(np.max(lat)),
            "geospatial_lon_min": float(np.min(lon)),
            "geospatial_lon_max": float(np.max(lon)),
            "geospatial_vertical_min": float(np.min(depth)),
            "geospatial_vertical_max": float(np.max(depth)),
            "geospatial_vertical_positive": "down",
            "geospatial_vertical_units": "m",
            "time_coverage_start": start.strftime("%Y-%m-%dT%H:%M:%SZ"),
            "time_coverage_end": end.strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
    )
    return out


def plot_profiles(files: list[Path], path: Path) -> Path:
    """The exported profiles, read back from their files: depth against time, by glider.

    Parameters
    ----------
    files : list of Path
        Profile files from :func:`export_run`.
    path : Path
        The PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    fig, ax = plt.subplots(figsize=(9.5, 4))
    colours: dict[str, str] = {}
    for f in files:
        glider = f.name.split("-")[0]
        with xr.open_dataset(f) as p:
            line = ax.plot(
                p["time"].values,
                p["depth"].values,
                ".-",
                color=colours.get(glider),
                label=None if glider in colours else glider,
                lw=1,
                ms=3,
            )[0]
        colours.setdefault(glider, line.get_color())
    ax.invert_yaxis()
    ax.set(xlabel="time (UTC)", ylabel="depth [m]", title=f"{len(files)} IOOS Glider DAC profiles")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="glider")
    fig.autofmt_xdate()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
