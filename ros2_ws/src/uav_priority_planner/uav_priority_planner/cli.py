"""
``uav-planner``: the project's command line.

Subcommands: ``plan`` (the main job without ROS), ``los`` (line of sight of segments),
``regions`` (each user's exact service region, as GeoJSON), ``simplify`` (the paper's model
reduction, to cuboid JSON), ``scenario`` (seeded users and station for a map), ``vehicle`` (a
MAVSDK vehicle that receives missions) and ``demo`` (the whole ROS pipeline on the embedded
Helsinki map); ``export`` writes a plan's mission as a QGroundControl ``.plan`` or
``QGC WPL 110`` file; ``upload`` sends it to a vehicle over MAVLink and verifies it;
``figure`` draws the paper's figures as PNG (``--map synthetic``: the synthetic downtown);
``view`` writes an interactive 3D view of a plan (HTML). With a fleet in the config (``uavs``)
``plan`` writes a fleet plan, ``upload`` sends each vehicle its route, and ``export``,
``view`` and ``fly`` take one vehicle's (``--vehicle``).
Every command that reads or writes local metres takes ``--origin LAT,LON[,ALT]`` (or the
config's ``origin``); without it the origin is the centre of the map, and it is printed and
recorded in every output.
"""

import argparse
import os
import sys
import time
from typing import Optional

import numpy as np

from .core.config import load_config
from .core.errors import InvalidInputError, PlannerError
from .core.frames import GeodeticOrigin
from .core.maps import default_map_path, load_map
from .core.users_io import read_users
from .paper.options import add_figure_arguments


def _origin_arg(text: str) -> GeodeticOrigin:
    try:
        parts = [float(p) for p in text.split(',')]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f'--origin must be LAT,LON[,ALT], got {text!r}') from err
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f'--origin must be LAT,LON[,ALT], got {text!r}')
    try:
        return GeodeticOrigin(*parts)
    except InvalidInputError as err:
        raise argparse.ArgumentTypeError(str(err)) from err


def _add_map_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('--map', help='map file (.osm.pbf, .osm, .geojson, CityJSON, a mesh, cuboid '
                   'JSON); default: the embedded Helsinki extract')
    p.add_argument('--config', help='YAML config file (defaults: see README)')
    p.add_argument('--origin', type=_origin_arg, metavar='LAT,LON[,ALT]',
                   help='geodetic origin of the local frame (default: config, else map centre)')


def _load_map(ns, config):
    """Load the map of ``ns`` in the frame fixed by --origin, else the config's, else centre."""
    origin = ns.origin if ns.origin is not None else config.origin.geodetic()
    obstacle_map = load_map(ns.map or default_map_path(), config.buildings, origin)
    o = obstacle_map.origin
    cover = obstacle_map.cover_stats
    print(f'map {obstacle_map.source}: {cover.buildings} buildings as {cover.cuboids} cuboids '
          f'(+{cover.over_coverage_pct:.1f} % footprint area)', file=sys.stderr)
    print(f'origin {o.lat_deg:.7f}, {o.lon_deg:.7f}, {o.alt_m:.1f} m '
          f'({"given" if origin is not None else "centre of the map"})', file=sys.stderr)
    return obstacle_map


def _cmd_plan(ns) -> int:
    from .core.plan import plan_summary
    from .core.planning import plan_mission
    overrides = {'planner.iw': ns.iw, 'uav.altitude_m': ns.altitude_m, 'planner.seed': ns.seed,
                 'planner.method': ns.method, 'planner.time_limit_s': ns.time_limit_s,
                 'planner.iterations': ns.iterations}
    config = load_config(ns.config, overrides)
    if config.uavs and ns.figure:
        raise InvalidInputError("plan --figure draws one vehicle's plan: for a fleet, plan "
                                'first, then `uav-planner view --plan FILE --vehicle NAME`')
    t0 = time.monotonic()
    obstacle_map = _load_map(ns, config)
    users = read_users(ns.users, obstacle_map.origin)
    if config.uavs:
        return _plan_fleet(ns, config, obstacle_map, users, t0)
    with _workers(config) as workers:
        result = plan_mission(obstacle_map, users, config, workers=workers)
    if result.plan is None:
        return _no_plan(result)
    result.plan.write_json(ns.out)
    if ns.figure:
        from .view.png import plot_plan
        plot_plan(result.plan, obstacle_map, result.areas, ns.figure)
    print(plan_summary(result.plan))
    stats = result.plan.stats
    closest = stats['closest_clearance_m']
    print(f'flight levels {", ".join(f"{h:g}" for h in stats["levels_m"])} m, '
          f'{stats["transit_corners"]} transit corners, closest leg '
          + (f'{closest:.2f} m from obstacle {stats["closest_obstacle"]}' if closest is not None
             else 'clear of every obstacle by > 100 m')
          + f' (clearance {config.uav.clearance_m:g} m, ceiling '
          f'{config.uav.max_altitude_m:g} m)')
    print(f'wrote {ns.out} in {time.monotonic() - t0:.1f} s')
    return 0 if result.plan.feasible else 3


def _workers(config):
    """
    Return the planner's workers as a context manager (``planner.workers``).

    In-process (0): a null context giving None, and Ray is not imported; else a
    :class:`workers.Workers`, closed (Ray shut down if it was started) on leaving.
    """
    import contextlib

    from .workers import ray_workers
    workers = ray_workers(config.planner.workers)
    return contextlib.nullcontext(None) if workers is None else workers


def _no_plan(result) -> int:
    """Say why planning gave no plan; return the exit code (2: unsafe, else 1)."""
    print(f'uav-planner plan: {result.status}: {result.message}', file=sys.stderr)
    return 2 if result.status == 'unsafe' else 1


def _plan_fleet(ns, config, obstacle_map, users, t0: float) -> int:
    """Plan the fleet of ``config.uavs`` and write the fleet plan file."""
    from .core.fleet_plan import plan_fleet
    with _workers(config) as workers:
        result = plan_fleet(obstacle_map, users, config, workers=workers)
    if result.plan is None:
        return _no_plan(result)
    result.plan.write_json(ns.out)
    print(result.plan.summary())
    for v in result.plan.vehicles:
        if v.plan is not None:
            closest = v.plan.stats['closest_clearance_m']
            levels = ', '.join(f'{h:g}' for h in v.plan.stats['levels_m'])
            print(f'{v.name}: flight levels {levels} m, closest leg '
                  + (f'{closest:.2f} m' if closest is not None else 'clear by > 100 m'))
    print(f'wrote {ns.out} in {time.monotonic() - t0:.1f} s')
    return 0 if result.plan.feasible else 3


def _load_prisms(ns, config):
    """Load only the exact model of the map of ``ns`` (no cuboid cover), as ``_load_map``."""
    from .core.maps import load_prisms
    origin = ns.origin if ns.origin is not None else config.origin.geodetic()
    prisms, map_origin, source = load_prisms(ns.map or default_map_path(), config.buildings,
                                             origin)
    print(f'map {source}: {len(set(prisms.building_ids))} buildings as {len(prisms)} convex '
          f'prisms', file=sys.stderr)
    print(f'origin {map_origin.lat_deg:.7f}, {map_origin.lon_deg:.7f}, {map_origin.alt_m:.1f} m '
          f'({"given" if origin is not None else "centre of the map"})', file=sys.stderr)
    return prisms, map_origin, source


def _cmd_los(ns) -> int:
    from concurrent.futures import ThreadPoolExecutor

    from .core.geometry.los import LosIndex
    from .core.segments_io import read_segments, write_blocked
    config = load_config(ns.config)
    # The file is parsed (mostly without the GIL) while the map loads and the index builds.
    with ThreadPoolExecutor(max_workers=1) as pool:
        reading = pool.submit(read_segments, ns.segments)
        try:
            prisms, o, source = _load_prisms(ns, config)
            index = LosIndex(prisms)
        except PlannerError:
            reading.result()       # a bad segments file is reported first, as before
            raise
        segments = reading.result()
    t0 = time.monotonic()
    xyz = segments.xyz_m
    blocked = index.blocked(xyz[:, :3], xyz[:, 3:])
    elapsed = time.monotonic() - t0
    write_blocked(ns.out, f'map frame ENU [m], origin lat_deg={o.lat_deg!r} '
                  f'lon_deg={o.lon_deg!r} alt_m={o.alt_m!r}; map {source}', segments, blocked)
    print(f'{len(xyz)} segments, {int(blocked.sum())} blocked, against {len(prisms)} prisms '
          f'in {elapsed:.3f} s; wrote {ns.out}')
    return 0


def _cmd_regions(ns) -> int:
    import json

    import shapely

    from .core.frames import enu_to_geodetic
    from .core.link import d_max_m
    from .core.regions import service_region
    config = load_config(ns.config, {'uav.altitude_m': ns.altitude_m})
    prisms, origin, source = _load_prisms(ns, config)
    users = read_users(ns.users, origin)

    def to_wgs84(coords):
        lat, lon, _ = enu_to_geodetic(coords[:, 0], coords[:, 1], np.zeros(len(coords)), origin)
        return np.column_stack([lon, lat])

    regions = [service_region(user, float(d_max_m(user.w, config.link)), ns.altitude_m, prisms)
               for user in users]
    # Every region's vertices to WGS84 in one call, written as GeoJSON by GEOS (its writer
    # gives each coordinate's shortest round-trip digits, as json does) in one call too.
    geoms = shapely.transform(np.array([r.polygon for r in regions], dtype=object), to_wgs84)
    texts = shapely.to_geojson(geoms)
    features = []
    for user, region, geom, text in zip(users, regions, geoms, texts):
        props = json.dumps({'id': user.user_id, 'w': user.w, 'd_max_m': region.d_max_m,
                            'radius_m': region.radius_m, 'area_m2': region.area_m2,
                            'reason': region.reason})
        features.append(f'{{"type": "Feature", "geometry": '
                        f'{"null" if geom.is_empty else text}, "properties": {props}}}')
        print(f'{user.user_id}: w={user.w:.2f} d_max={region.d_max_m:.1f} m '
              f'area={region.area_m2:.0f} m2' + (f' ({region.reason})' if region.reason else ''))
    head = json.dumps({'type': 'FeatureCollection', 'altitude_m': ns.altitude_m,
                       'origin': origin.to_dict(), 'map': source})
    with open(ns.out, 'w', encoding='utf-8') as out:
        out.write(f'{head[:-1]}, "features": [{", ".join(features)}]}}\n')
    print(f'wrote {len(features)} regions at {ns.altitude_m} m to {ns.out}')
    return 0


def _cmd_simplify(ns) -> int:
    import dataclasses

    from .core.maps.cuboid_json import write_cuboid_json
    from .core.simplify import simplify
    config = load_config(ns.config)
    obstacle_map = _load_map(ns, config)
    merged, report = simplify(obstacle_map.cuboids, ns.height_tolerance_m, ns.gap_m,
                              ns.max_area_growth)
    write_cuboid_json(dataclasses.replace(obstacle_map, cuboids=merged, buildings=()), ns.out)
    print(f'cuboids: {report.count_before} -> {report.count_after}; union volume '
          f'{report.union_volume_before_m3:.0f} -> {report.union_volume_after_m3:.0f} m3 '
          f'(added {report.added_volume_m3:.0f} m3, '
          f'{100.0 * report.added_volume_m3 / max(report.union_volume_before_m3, 1e-9):.1f} %);'
          f' wrote {ns.out}')
    return 0


def _cmd_scenario(ns) -> int:
    from .core.scenario import random_users, roof_station_xy, write_scenario_config
    from .core.users_io import write_users_csv
    config = load_config(ns.config)
    obstacle_map = _load_map(ns, config)
    users = random_users(obstacle_map, ns.n_users, ns.seed)
    write_users_csv(ns.users_out, users, obstacle_map.origin)
    write_scenario_config(ns.config_out, obstacle_map.origin, roof_station_xy(obstacle_map),
                          ns.seed)
    print(f'wrote {len(users)} users to {ns.users_out} and the origin and station to '
          f'{ns.config_out}')
    return 0


def _read_any_plan(path: str):
    """Return the Plan or FleetPlan of a plan file; InvalidInputError names the file."""
    import json

    from .core.fleet_plan import FleetPlan, is_fleet_plan
    from .core.plan import Plan
    try:
        with open(path, encoding='utf-8') as src:
            data = json.load(src)
        return (FleetPlan.from_json_dict(data) if is_fleet_plan(data)
                else Plan.from_json_dict(data))
    except OSError as err:
        raise InvalidInputError(f'plan file {path}: cannot read: {err.strerror}') from err
    except ValueError as err:
        raise InvalidInputError(f'plan file {path}: {err}') from err


def _read_plan(path: str, vehicle: Optional[str] = None):
    """
    Return the plan of a plan file, or of vehicle ``vehicle`` of a fleet plan file.

    InvalidInputError names the file on failure, and what to give for a fleet plan.
    """
    from .core.fleet_plan import FleetPlan
    plan = _read_any_plan(path)
    if not isinstance(plan, FleetPlan):
        if vehicle is not None:
            raise InvalidInputError(f'plan file {path}: --vehicle {vehicle}: not a fleet plan')
        return plan
    names = ', '.join(v.name for v in plan.vehicles)
    if vehicle is None:
        raise InvalidInputError(f'plan file {path} is a fleet plan ({names}): give --vehicle '
                                'NAME')
    try:
        chosen = plan.vehicle(vehicle)
    except InvalidInputError as err:
        raise InvalidInputError(f'plan file {path}: {err}') from err
    if chosen.plan is None:
        raise InvalidInputError(f'plan file {path}: vehicle {vehicle} stays at its station '
                                '(no plan)')
    return chosen.plan


def _limits(config, vehicle: Optional[str]):
    """Return the clearance and airspace of vehicle ``vehicle`` of the config (or its uav)."""
    from .core.safety import SafetyLimits
    for v in config.uavs:
        if v.name == vehicle:
            return SafetyLimits.of(v.uav)
    return SafetyLimits.of(config.uav)


def _read_safe_plan(ns):
    """
    Return the plan file of ``ns`` once it passes the clearance check over its map.

    A plan file can be edited by hand: before a plan leaves as a mission or an upload, it
    is checked again over the map (``--map``, in the plan's own frame) with the config's
    clearance and airspace (:func:`core.safety.require_safe`; UnsafePlanError: exit 2); for
    a vehicle of a fleet plan (``--vehicle``), that vehicle's in the config's ``uavs``.
    """
    from .core.safety import require_safe
    vehicle = getattr(ns, 'vehicle', None)
    plan = _read_plan(ns.plan, vehicle)
    config = load_config(ns.config)
    ns.origin = ns.origin or plan.origin
    report = require_safe(plan, _load_map(ns, config), _limits(config, vehicle))
    print(report.summary(), file=sys.stderr)
    return plan


def _cmd_export(ns) -> int:
    from .core.mission_files import export_mission
    plan = _read_safe_plan(ns)
    text = export_mission(plan, ns.format, ns.profile, frame=ns.frame, end=ns.end,
                          acceptance_radius_m=ns.acceptance_radius_m)
    with open(ns.out, 'w', encoding='utf-8') as out:
        out.write(text)
    print(f'wrote the {ns.profile} mission of {ns.plan} ({len(plan.waypoints)} waypoints, '
          f'frame {ns.frame}, end {ns.end}) as {ns.format} to {ns.out}')
    return 0


def _cmd_upload(ns) -> int:
    from .core.fleet_plan import FleetPlan
    from .core.mission import mission_items_from_plan
    from .core.safety import require_safe
    from .mavlink.upload import upload_mission, UploadConfig
    read = _read_any_plan(ns.plan)
    config = load_config(ns.config)
    # (name, plan, url, sysid) of every vehicle to upload to, all resolved before any upload.
    if isinstance(read, FleetPlan):
        urls = _fleet_urls(ns.url or [], read)
        chosen = [read.vehicle(ns.vehicle)] if ns.vehicle else [
            v for v in read.vehicles if v.plan is not None]
        jobs = []
        for v in chosen:
            if v.plan is None:
                raise InvalidInputError(f'vehicle {v.name} stays at its station (no '
                                        'plan)')
            url = urls.get(v.name, v.mavlink_url)
            if url is None:
                raise InvalidInputError(f'vehicle {v.name}: no MAVLink URL: give --url '
                                        f'{v.name}=URL, or mavlink_url in its uavs entry')
            jobs.append((v.name, v.plan, url, v.sysid))
    else:
        if ns.vehicle is not None:
            raise InvalidInputError(f'plan file {ns.plan}: --vehicle {ns.vehicle}: not a fleet '
                                    'plan')
        if not ns.url or len(ns.url) != 1:
            raise InvalidInputError('give one --url (the vehicle of the plan)')
        jobs = [(None, read, ns.url[0], 0)]
    first = jobs[0][1] if jobs else None
    ns.origin = ns.origin or (first.origin if first is not None else None)
    obstacle_map = _load_map(ns, config)
    for name, plan, _, _ in jobs:
        report = require_safe(plan, obstacle_map, _limits(config, name))
        print((f'{name}: ' if name else '') + report.summary(), file=sys.stderr)
    failed = []
    for name, plan, url, sysid in jobs:
        items = mission_items_from_plan(plan, ns.acceptance_radius_m, profile=ns.profile)
        # The profile says what the vehicle keeps of each item (ArduPilot: its own home at 0).
        params = UploadConfig(profile=ns.profile, signing_key=ns.signing_key or '',
                              target_system=sysid)
        result = upload_mission(url, items, timeout_s=ns.timeout_s, params=params)
        who = f'{name} (system {sysid}) ' if name else ''
        if not result.success:
            print(f'uav-planner upload: {who}failed ({result.error}): {result.message}',
                  file=sys.stderr)
            failed.append(name or url)
            continue
        print(f'{who}{ns.profile} {result.message} in {result.elapsed_s:.1f} s ({url})')
    if failed and len(jobs) > 1:
        print(f'uav-planner upload: {len(failed)} of {len(jobs)} vehicles failed: '
              f'{", ".join(failed)}', file=sys.stderr)
    return 1 if failed else 0


def _fleet_urls(given: list, fleet) -> dict:
    """Return {vehicle name: URL} of ``--url NAME=URL`` arguments (names checked)."""
    names = {v.name for v in fleet.vehicles}
    urls = {}
    for text in given:
        name, sep, url = text.partition('=')
        if not sep or name not in names or not url:
            raise InvalidInputError(f'--url {text!r}: a fleet plan takes --url NAME=URL '
                                    f'with NAME one of {", ".join(sorted(names))}')
        urls[name] = url
    return urls


def _check_flown(plan, obstacle_map, record, acceptance_radius_m: float):
    """Return (track, report) of a flight record against its plan (map frame, relative z)."""
    from .core.constants import FLOWN_TOLERANCE_M
    from .core.flight_check import check_flight
    from .core.geometry.los import LosIndex
    track = record.track(plan.origin, plan.station_m[2])
    report = check_flight(plan, track, LosIndex(obstacle_map.prisms),
                          acceptance_radius_m=acceptance_radius_m,
                          tolerance_m=FLOWN_TOLERANCE_M, reached=record.reached_events(),
                          profile=record.autopilot, ground_band_m=FLOWN_TOLERANCE_M,
                          landing_tolerance_m=acceptance_radius_m + FLOWN_TOLERANCE_M)
    return track, report


def _cmd_view(ns) -> int:
    from .core.flight_check import read_flight_json
    if ns.out is None and ns.figure is None:
        raise InvalidInputError('view: give --out (the 3D HTML view), --figure (a flight '
                                'figure, with --flight) or both')
    if ns.figure is not None and ns.flight is None:
        raise InvalidInputError('view: --figure draws planned vs flown: give --flight too')
    plan = _read_plan(ns.plan, ns.vehicle)
    record = read_flight_json(ns.flight) if ns.flight is not None else None
    config = load_config(ns.config)
    # The map in the plan's own frame, so that both line up.
    ns.origin = ns.origin or plan.origin
    obstacle_map = _load_map(ns, config)
    if ns.out is not None:
        from .view.html3d import write_plan_html
        path = write_plan_html(plan, obstacle_map, ns.out, cdn=ns.cdn)
        print(f'wrote {path} ({path.stat().st_size / 1e6:.1f} MB): {len(plan.users)} users, '
              f'{len(plan.waypoints)} waypoints, {len(obstacle_map.cuboids)} cuboids')
    if record is not None:
        from .view.png import plot_flight
        track, report = _check_flown(plan, obstacle_map, record, ns.acceptance_radius_m)
        print(report.table())
        if ns.figure is not None:
            plot_flight(plan, obstacle_map, track, report, ns.figure)
            print(f'wrote {ns.figure}: planned vs flown ({record.autopilot})')
    return 0


def _cmd_fly(ns) -> int:
    from .core.flight_check import FlightRecord, write_flight_json
    from .core.mission import mission_items_from_plan
    from .mavlink.flight import FlightConfig, fly_mission
    plan = _read_safe_plan(ns)
    n_items = len(mission_items_from_plan(plan, ns.acceptance_radius_m, profile=ns.profile))
    print(f'flying the {ns.profile} mission of {ns.plan} ({n_items} items) at {ns.url}; the '
          'vehicle must hold it (uav-planner upload)')
    flown = fly_mission(ns.url, ns.profile, n_items, FlightConfig(mission_timeout_s=ns.timeout_s))
    print(f'{"flown" if flown.success else "failed (" + flown.error + ")"}: {flown.message}')
    if len(flown.t_s) < 2:
        return 1
    record = FlightRecord(ns.profile, flown.t_s, flown.lat_deg, flown.lon_deg,
                          flown.alt_amsl_m, flown.rel_alt_m, tuple(flown.events),
                          {'used_mah': flown.battery_used_mah,
                           'remaining_pct_start': flown.battery_remaining_pct_start,
                           'remaining_pct_end': flown.battery_remaining_pct_end})
    write_flight_json(ns.out, record)
    print(f'wrote {ns.out}: {len(flown.t_s)} samples, {len(flown.events)} events')
    ns.origin = ns.origin or plan.origin
    obstacle_map = _load_map(ns, load_config(ns.config))
    track, report = _check_flown(plan, obstacle_map, record, ns.acceptance_radius_m)
    print(report.table())
    if ns.figure is not None:
        from .view.png import plot_flight
        plot_flight(plan, obstacle_map, track, report, ns.figure)
        print(f'wrote {ns.figure}: planned vs flown')
    return 0 if flown.success else 1


def _cmd_figure(ns) -> int:
    from .paper.figures import run_figure
    return run_figure(ns)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='uav-planner', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('plan', help='plan a mission from a map and a users file (no ROS); a '
                       'fleet plan when the config has uavs')
    _add_map_args(p)
    p.add_argument('--users', required=True, help='users file (.csv or .json)')
    p.add_argument('--iw', type=float, help='priority exponent I_w (planner.iw)')
    p.add_argument('--altitude-m', type=float, help='flight altitude [m] (uav.altitude_m)')
    p.add_argument('--seed', type=int, help='random seed (planner.seed)')
    p.add_argument('--method', help='optimization method (planner.method)')
    p.add_argument('--time-limit-s', type=float, help='optimizer bound [s]')
    p.add_argument('--iterations', type=int, help='Algorithm 6 iterations (planner.iterations)')
    p.add_argument('--out', required=True, help='plan JSON to write')
    p.add_argument('--figure', help='PNG figure to write')
    s = sub.add_parser('los', help='line of sight of segments (CSV x0,y0,z0,x1,y1,z1 in metres)')
    _add_map_args(s)
    s.add_argument('--segments', required=True, help='CSV of segments in the map frame [m]')
    s.add_argument('--out', required=True, help='CSV to write: the segments and blocked 0/1')
    r = sub.add_parser('regions', help="each user's exact service region (GeoJSON, WGS84)")
    _add_map_args(r)
    r.add_argument('--users', required=True, help='users file (.csv or .json)')
    r.add_argument('--altitude-m', type=float, required=True, help='UAV altitude [m]')
    r.add_argument('--out', required=True, help='GeoJSON file to write')
    m = sub.add_parser('simplify', help='merge touching cuboids of similar height (cuboid JSON)')
    _add_map_args(m)
    m.add_argument('--height-tolerance-m', type=float, required=True,
                   help="largest spread of the merged cuboids' tops [m]")
    m.add_argument('--gap-m', type=float, default=0.0,
                   help='footprints this close count as touching [m]')
    m.add_argument('--max-area-growth', type=float,
                   help='refuse merges growing the footprint area by more than this fraction')
    m.add_argument('--out', required=True, help='cuboid JSON to write (a map load_map reads)')
    c = sub.add_parser('scenario', help='seeded users on open ground and a station on a roof')
    _add_map_args(c)
    c.add_argument('--n-users', type=int, default=12)
    c.add_argument('--seed', type=int, default=0)
    c.add_argument('--users-out', required=True, help='users CSV to write')
    c.add_argument('--config-out', required=True,
                   help='YAML config to write (origin, station, seed)')
    e = sub.add_parser('export', help='write the mission of a plan as a QGroundControl .plan '
                       'or QGC WPL 110 file')
    _add_map_args(e)
    e.add_argument('--plan', required=True, help='plan JSON to read')
    e.add_argument('--vehicle', help='with a fleet plan: the vehicle whose plan to export')
    e.add_argument('--format', required=True, choices=('plan', 'wpl'),
                   help='plan: QGroundControl .plan JSON; wpl: QGC WPL 110 text')
    e.add_argument('--profile', required=True, choices=('px4', 'ardupilot'),
                   help='autopilot (ardupilot: a home item at seq 0)')
    e.add_argument('--frame', choices=('relative', 'amsl'), default='relative',
                   help='altitudes above the station (default) or AMSL (z + origin altitude)')
    e.add_argument('--end', choices=('land', 'rtl'), default='land',
                   help='NAV_LAND at the station (default) or NAV_RETURN_TO_LAUNCH')
    e.add_argument('--acceptance-radius-m', type=float, default=2.0,
                   help='waypoint acceptance radius [m] (default 2)')
    e.add_argument('--out', required=True, help='mission file to write')
    u = sub.add_parser('upload', help="upload a plan's mission over MAVLink and verify it by "
                       'downloading it back (exit 0 only when the vehicle holds it)')
    _add_map_args(u)
    u.add_argument('--plan', required=True, help='plan JSON (or fleet plan JSON) to read')
    u.add_argument('--url', action='append',
                   help='vehicle connection, e.g. udpout:127.0.0.1:14550 (pymavlink URL); '
                   'for a fleet plan NAME=URL, once per vehicle (default: its mavlink_url)')
    u.add_argument('--vehicle', help="with a fleet plan: upload only this vehicle's plan "
                   '(default: every vehicle that flies)')
    u.add_argument('--profile', required=True, choices=('px4', 'ardupilot'),
                   help='autopilot (ardupilot: a home item at seq 0)')
    u.add_argument('--timeout-s', type=float, default=60.0,
                   help='bound of the whole upload and verification [s] (default 60)')
    u.add_argument('--acceptance-radius-m', type=float, default=2.0,
                   help='waypoint acceptance radius [m] (default 2)')
    u.add_argument('--signing-key', help='MAVLink 2 signing key, 64 hex digits (32 bytes)')
    v = sub.add_parser('view', help='an interactive 3D view of a plan over its city (HTML, '
                       'plotly)')
    v.add_argument('--plan', required=True, help='plan JSON to show')
    v.add_argument('--vehicle', help='with a fleet plan: the vehicle whose plan to show')
    _add_map_args(v)
    v.add_argument('--out', help='HTML file to write (the 3D view)')
    v.add_argument('--cdn', action='store_true',
                   help='load plotly.js from its CDN (small file) instead of embedding it')
    v.add_argument('--flight', help='a flight record (uav-planner fly --out): check the flown '
                   'track against the plan and print the tables')
    v.add_argument('--figure', help='PNG to write: planned vs flown (needs --flight)')
    v.add_argument('--acceptance-radius-m', type=float, default=2.0,
                   help='waypoint acceptance radius of the check [m] (default 2)')
    f = sub.add_parser('fly', help='fly the mission a vehicle holds (after upload): arm, '
                       'AUTO, land; record the track and check it against the plan')
    _add_map_args(f)
    f.add_argument('--plan', required=True, help='the plan JSON whose mission was uploaded')
    f.add_argument('--vehicle', help='with a fleet plan: the vehicle that flies')
    f.add_argument('--url', required=True, help='vehicle connection (uav-planner sitl prints '
                   'it), e.g. tcp:127.0.0.1:5760')
    f.add_argument('--profile', required=True, choices=('px4', 'ardupilot'), help='autopilot')
    f.add_argument('--timeout-s', type=float, default=900.0,
                   help='bound of the flight, from the mission start to the disarm [s]')
    f.add_argument('--acceptance-radius-m', type=float, default=2.0,
                   help='waypoint acceptance radius [m] (default 2)')
    f.add_argument('--out', required=True, help='flight record JSON to write')
    f.add_argument('--figure', help='PNG to write: planned vs flown')
    sub.add_parser('sitl', help='start ArduCopter or PX4 SITL on loopback (see --help)',
                   add_help=False)
    g = sub.add_parser('figure', help="the paper's figures as PNG (see paper/figures.py); "
                       '--map synthetic: the synthetic downtown')
    _add_map_args(g)
    add_figure_arguments(g)
    sub.add_parser('vehicle', help='a MAVSDK vehicle that receives missions (see --help)',
                   add_help=False)
    d = sub.add_parser('demo', help='the whole pipeline through ROS on the embedded map')
    d.add_argument('--out-dir', default='out/demo')
    d.add_argument('--n-users', type=int, default=12)
    d.add_argument('--seed', type=int, default=0)
    return parser


def main(argv=None) -> int:
    """Run the ``uav-planner`` command."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['vehicle']:
        from .mavlink.sim_vehicle import main as vehicle_main
        return vehicle_main(argv[1:])
    if argv[:1] == ['sitl']:
        from .mavlink.sitl import main as sitl_main
        return sitl_main(argv[1:])
    ns = _parser().parse_args(argv)
    commands = {'plan': _cmd_plan, 'los': _cmd_los, 'regions': _cmd_regions,
                'simplify': _cmd_simplify, 'scenario': _cmd_scenario, 'export': _cmd_export,
                'upload': _cmd_upload, 'view': _cmd_view, 'figure': _cmd_figure,
                'fly': _cmd_fly}
    try:
        if ns.command in commands:
            return commands[ns.command](ns)
        from .demo import run_demo
        return run_demo(ns.out_dir, ns.n_users, ns.seed)
    except PlannerError as err:
        print(f'uav-planner {ns.command}: {err}', file=sys.stderr)
        return 2


#: Commands whose process ends without the interpreter's teardown (see console_main).
_FAST_EXIT = ('los', 'regions')


def console_main() -> None:
    """
    Run ``uav-planner`` as a program (the console script) and exit with its code.

    ``los`` and ``regions`` then end the process with ``os._exit`` once their output is
    written and stdout and stderr are flushed: the interpreter's teardown of numba's and
    pyarrow's state takes about 0.4 s, a sixth of a ``los`` run on a million segments, and
    frees nothing these commands still need (they start no thread or process that outlives
    them, and write their files through closed ``with`` blocks).
    """
    rc = main()
    if sys.argv[1:2] and sys.argv[1] in _FAST_EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    sys.exit(rc)


if __name__ == '__main__':
    console_main()
