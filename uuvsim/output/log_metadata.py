"""The discovery metadata of a run's log: ACDD-1.3 global attributes.

What a data catalogue or a glider-data pipeline reads before it opens a variable: what the file
is, where and when it lies (from the mission's origin and start time and the flown positions),
who made it and under which licence. The scenario's ``[metadata]`` table sets the people and the
licence; the rest follows from the run.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np

import uuvsim
from uuvsim.output.geo import to_lat_lon


def _iso(t: datetime) -> str:
    return t.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def acdd_attributes(result) -> dict:
    """ACDD-1.3 global attributes of ``result``'s log (with the run's own facts).

    Parameters
    ----------
    result : uuvsim.simulation.RunResult
        The run.
    """
    return {
        **_identification(result),
        **_people(result.scenario.metadata),
        **_coverage(result),
        **_platform(result.scenario),
    }


def _identification(result) -> dict:
    """What the file is, where it came from, and when it was made."""
    sc, m, sample_s = result.scenario, result.record.samples, result.units.sample_s
    meta = sc.metadata
    now = _iso(datetime.now(UTC))
    kind = "MuJoCo gliders" if sc.plant.kind == "mujoco" else "the kinematic model of eq. (2)"
    return {
        "title": meta.title or f"uuvsim run of {sc.name}",
        "summary": meta.summary
        or (
            f"{sc.description or sc.name}. Simulated positions, headings, speeds, depths, "
            f"formation slots, fault states, sensor readings and localisation estimates of "
            f"{len(sc.vehicles)} vehicles over {m} samples of {sample_s:g} s, flown on {kind}."
        ),
        "keywords": ", ".join(meta.keywords),
        "keywords_vocabulary": "GCMD Science Keywords",
        "id": f"uuvsim-{sc.name}-seed{sc.seed}",
        "naming_authority": meta.naming_authority,
        "history": f"{now} written by uuvsim {uuvsim.__version__} from scenario {sc.name}",
        "source": f"uuvsim {uuvsim.__version__} simulation, plant: {sc.plant.kind}",
        "processing_level": "simulated (model output, not observations)",
        "comment": "positions in x and y are metres east and north of the mission origin",
        "acknowledgement": meta.acknowledgement,
        "license": meta.license,
        "standard_name_vocabulary": "CF Standard Name Table v93",
        "date_created": now,
        "date_modified": now,
        "date_issued": now,
        "date_metadata_modified": now,
    }


def _people(meta) -> dict:
    """Who made the data and for which project (the scenario's ``[metadata]``)."""
    return {
        "creator_name": meta.creator_name,
        "creator_email": meta.creator_email,
        "creator_url": meta.creator_url,
        "creator_type": meta.creator_type,
        "creator_institution": meta.institution,
        "institution": meta.institution,
        "project": meta.project,
        "program": meta.project,
        "publisher_name": meta.creator_name,
        "publisher_email": meta.creator_email,
        "publisher_url": meta.creator_url,
        "publisher_type": meta.creator_type,
        "publisher_institution": meta.institution,
        "contributor_name": meta.creator_name,
        "contributor_role": "principalInvestigator",
    }


def _coverage(result) -> dict:
    """Where and when the data lie: the flown positions and depths, the mission's times."""
    sc, rec = result.scenario, result.record
    m = rec.samples
    length_m, sample_s = result.units.length_m, result.units.sample_s
    origin = (sc.mission.origin.lat, sc.mission.origin.lon)
    lat, lon = to_lat_lon(rec.q[:m, :, 0] * length_m, rec.q[:m, :, 1] * length_m, origin)
    depth = rec.depth[:m]
    start = sc.mission.start_time
    end = start + timedelta(seconds=max(m - 1, 0) * sample_s)

    def bound(values, reduce):
        finite = values[np.isfinite(values)]
        return float(reduce(finite)) if finite.size else float("nan")

    return {
        "geospatial_bounds_crs": "EPSG:4326",
        "geospatial_bounds_vertical_crs": "EPSG:5831",
        "geospatial_lat_min": bound(lat, np.min),
        "geospatial_lat_max": bound(lat, np.max),
        "geospatial_lat_units": "degrees_north",
        "geospatial_lon_min": bound(lon, np.min),
        "geospatial_lon_max": bound(lon, np.max),
        "geospatial_lon_units": "degrees_east",
        "geospatial_vertical_min": bound(depth, np.min),
        "geospatial_vertical_max": bound(depth, np.max),
        "geospatial_vertical_units": "m",
        "geospatial_vertical_positive": "down",
        "geospatial_bounds": _bounds_wkt(lat, lon),
        "time_coverage_start": _iso(start),
        "time_coverage_end": _iso(end),
        "time_coverage_duration": f"PT{max(m - 1, 0) * sample_s:g}S",
        "time_coverage_resolution": f"PT{sample_s:g}S",
    }


def _platform(sc) -> dict:
    """The vehicles and instruments simulated, and the product's version."""
    meta = sc.metadata
    return {
        "cdm_data_type": "Trajectory",
        "platform": "Slocum-class underwater gliders (simulated)",
        "platform_vocabulary": "NERC Vocabulary Server, L06 platform categories",
        "instrument": "simulated AHRS, pressure sensor, acoustic modem ranging, GPS at the surface",
        "instrument_vocabulary": "GCMD Instruments",
        "product_version": uuvsim.__version__,
        "references": "A coordination architecture for UUV fleets (the architecture simulated)",
        "metadata_link": meta.metadata_link,
        "sea_name": meta.sea_name,
        "wmo_id": meta.wmo_id,
        "vehicle_model": ",".join(sorted({v.model for v in sc.vehicles})),
    }


def _bounds_wkt(lat: np.ndarray, lon: np.ndarray) -> str:
    """The flown area as a WKT polygon (its latitude/longitude box)."""
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not ok.any():
        return ""
    s, n = float(lat[ok].min()), float(lat[ok].max())
    w, e = float(lon[ok].min()), float(lon[ok].max())
    return (
        f"POLYGON (({s:.6f} {w:.6f}, {n:.6f} {w:.6f}, {n:.6f} {e:.6f}, {s:.6f} {e:.6f}, "
        f"{s:.6f} {w:.6f}))"
    )
