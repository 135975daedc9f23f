"""
A simulated vehicle that accepts MAVLink mission uploads and records them (demos, tests).

It is MAVSDK's MissionRawServer behind an autopilot component (system 1, component 1):
a ground station that sends it a heartbeat gets heartbeats back and can upload a mission
with the MAVLink mission protocol, download it back (MISSION_REQUEST_LIST), clear it
(MISSION_CLEAR_ALL) and set its current item (MISSION_SET_CURRENT). Each mission that arrives
is added to a JSON file::

    {"format_version": 1, "url": ..., "missions": [{"result": "SUCCESS", "items": [...]}]}

with the items as ``core.mission.items_to_dicts`` writes them (NaN params as null). The
file is written at start (no mission yet) and rewritten atomically at every arrival. An
arrival whose result is not BUSY replaces what the vehicle holds (MAVSDK keeps even the items
of a failed transfer); a BUSY one (an upload while a transfer runs) changes nothing.

With ``--fly-period-s P`` the vehicle "flies" each accepted mission: every P seconds the
current item is completed (MISSION_ITEM_REACHED, then MISSION_CURRENT of the next item).

Run as ``python -m uav_priority_planner.mavlink.sim_vehicle --url udpin://127.0.0.1:14540
--out received.json``; it prints one line per mission ('vehicle: mission K: N items
(RESULT)'), per current item ('vehicle: current item S') and per clear ('vehicle: mission
cleared'). It exits 0 once ``--missions`` missions were accepted (and flown, with
``--fly-period-s``) and ``--linger-s`` more seconds passed, so that a ground station can
download the last one back; with ``--missions 0`` it runs for ``--duration-s`` and exits 0.
It exits 1 if ``--duration-s`` passes before the missions came, 2 if the URL or the output
file cannot be used.

:class:`VehicleProcess` runs that command as a subprocess on 127.0.0.1 (for the demo, tests
and benchmarks): it puts this package's source on the subprocess's PYTHONPATH (so it runs the
same code as its caller), reads its stdout and stderr on threads, waits for its 'vehicle:
listening' line, tells when the vehicle holds a mission (:func:`wait_until_holds`) and stops
it. :func:`free_udp_port` picks its port (and any other free one).
"""

import argparse
from collections import deque
import json
import math
import os
import pathlib
import queue
import socket
import subprocess
import sys
import threading
import time
from typing import Optional, Sequence, Union

from ..core.errors import InvalidInputError
from ..core.mission import items_to_dicts, MissionItem
from ..core.validate import integer, real

#: Version of the received-missions file format.
RECEIVED_FORMAT_VERSION = 1

_ITEM_FIELDS = ('seq', 'frame', 'command', 'current', 'autocontinue', 'param1', 'param2',
                'param3', 'param4', 'x', 'y', 'z', 'mission_type')


def _write_atomically(path: str, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and os.replace."""
    tmp = f'{path}.tmp.{os.getpid()}'
    with open(tmp, 'w', encoding='utf-8') as out:
        json.dump(data, out, indent=2, allow_nan=False)
        out.write('\n')
    os.replace(tmp, path)


def _mission_record(result_name: str, rows: list) -> dict:
    """Return the file record of one mission from the raw item fields MAVSDK gave."""
    try:
        items = [MissionItem(**row) for row in rows]
    except InvalidInputError as err:
        # Still record what came, with non-finite numbers as null (strict JSON).
        clean = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                  for k, v in row.items()} for row in rows]
        return {'result': result_name, 'error': str(err), 'items': clean}
    return {'result': result_name, 'items': items_to_dicts(items)}


def held_items(out_path: str) -> Optional[list]:
    """
    Return the items (as dicts) the vehicle holds according to its file, or None.

    That is the last mission record whose result is not BUSY; None if there is none yet or
    the file cannot be read.

    Parameters
    ----------
    out_path
        The vehicle's received-missions file.

    """
    try:
        with open(out_path, encoding='utf-8') as src:
            missions = json.load(src)['missions']
    except (OSError, ValueError, KeyError, TypeError):
        return None
    for mission in reversed(missions):
        if mission.get('result') != 'BUSY':
            return mission.get('items')
    return None


def wait_until_holds(out_path: str, items: Sequence[MissionItem], timeout_s: float) -> bool:
    """
    Return True once the vehicle's file shows it holds ``items`` (False at the timeout).

    Parameters
    ----------
    out_path
        The vehicle's received-missions file.
    items
        The mission expected.
    timeout_s
        Longest wait [s].

    """
    want = items_to_dicts(items)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if held_items(out_path) == want:
            return True
        time.sleep(0.05)
    return False


def free_udp_port() -> int:
    """Return a UDP port on 127.0.0.1 that is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


class VehicleProcess:
    """
    The simulated vehicle as a subprocess (``python -m uav_priority_planner.mavlink.sim_vehicle``).

    It listens on ``udpin://127.0.0.1:port``; a ground station reaches it at :attr:`url`
    ('udpout:127.0.0.1:port'). The subprocess gets this package's source first on its
    PYTHONPATH, so it imports the same code as its caller. Its stdout lines are read on a
    thread (see :meth:`wait_line`), and its stderr too: the last lines are kept for the error
    messages. Use it as a context manager, or call :meth:`stop`.

    Parameters
    ----------
    out
        The vehicle's received-missions file (see the module docstring).
    port
        UDP port on 127.0.0.1 to listen on (default: :func:`free_udp_port`).
    duration_s
        ``--duration-s``: longest run [s].
    missions
        ``--missions``: exit after this many accepted missions; 0: run for ``duration_s``.
    fly_period_s
        ``--fly-period-s``: complete the current item every this many seconds; 0: do not fly.
    linger_s
        ``--linger-s``: serve this long after the last mission [s].
    start_timeout_s
        Wait this long for the 'vehicle: listening' line [s] (see :meth:`wait_line`); None:
        return at once (the vehicle starts while the caller goes on).
    sysid
        ``--sysid``: the vehicle's MAVLink system id.

    Raises
    ------
    TimeoutError
        If the vehicle did not start listening within ``start_timeout_s`` (it is stopped).
    RuntimeError
        If it exited before that (the message holds its stderr).

    """

    #: How many of the vehicle's last stderr lines are kept.
    STDERR_LINES = 40

    def __init__(self, out: Union[str, os.PathLike], port: Optional[int] = None,
                 duration_s: float = 60.0, missions: int = 1, fly_period_s: float = 0.0,
                 linger_s: float = 3.0, start_timeout_s: Optional[float] = 15.0,
                 sysid: int = 1) -> None:
        self.port = free_udp_port() if port is None else port
        #: Where a ground station reaches the vehicle.
        self.url = f'udpout:127.0.0.1:{self.port}'
        #: Where the vehicle listens.
        self.listen_url = f'udpin://127.0.0.1:{self.port}'
        self.out = pathlib.Path(out)
        source = str(pathlib.Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            p for p in (source, env.get('PYTHONPATH', '')) if p)
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'uav_priority_planner.mavlink.sim_vehicle',
             '--url', self.listen_url, '--out', str(self.out),
             '--duration-s', str(duration_s), '--missions', str(missions),
             '--fly-period-s', str(fly_period_s), '--linger-s', str(linger_s),
             '--sysid', str(sysid)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self._lines = queue.Queue()
        self._ended = False
        self._stderr = deque(maxlen=self.STDERR_LINES)
        self._stderr_lock = threading.Lock()
        self._readers = [threading.Thread(target=self._read_stdout, daemon=True),
                         threading.Thread(target=self._read_stderr, daemon=True)]
        for reader in self._readers:
            reader.start()
        if start_timeout_s is not None:
            try:
                self.wait_line('vehicle: listening', start_timeout_s)
            except BaseException:
                self.stop()
                raise

    def _read_stdout(self) -> None:
        for line in self.proc.stdout:
            self._lines.put(line.rstrip('\n'))
        self._lines.put(None)

    def _read_stderr(self) -> None:
        for line in self.proc.stderr:
            with self._stderr_lock:
                self._stderr.append(line.rstrip('\n'))

    def stderr_text(self) -> str:
        """Return the vehicle's last stderr lines (at most :attr:`STDERR_LINES`)."""
        with self._stderr_lock:
            return '\n'.join(self._stderr)

    def _exited(self, prefix: str) -> RuntimeError:
        """Return the error of a vehicle that exited before a ``prefix`` line."""
        try:
            self.proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            pass
        self._readers[1].join(timeout=5.0)
        return RuntimeError(f'vehicle exited (status {self.proc.returncode}) before a {prefix!r} '
                            f'line; its stderr:\n{self.stderr_text()}')

    def wait_line(self, prefix: str, timeout_s: float) -> str:
        """
        Return the vehicle's next stdout line that starts with ``prefix``.

        Lines before it are skipped (and gone for later calls).

        Parameters
        ----------
        prefix
            The start of the line, e.g. 'vehicle: mission 1:'.
        timeout_s
            Longest wait [s].

        Raises
        ------
        TimeoutError
            If no such line came within ``timeout_s``.
        RuntimeError
            If the vehicle exited first (the message holds its stderr).

        """
        deadline = time.monotonic() + timeout_s
        while True:
            if self._ended:
                raise self._exited(prefix)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f'vehicle printed no {prefix!r} line in {timeout_s:g} s; '
                                   f'its stderr:\n{self.stderr_text()}')
            try:
                line = self._lines.get(timeout=remaining)
            except queue.Empty:
                continue
            if line is None:
                self._ended = True
            elif line.startswith(prefix):
                return line

    def holds(self, items: Sequence[MissionItem], timeout_s: float = 5.0) -> bool:
        """
        Return True once the vehicle's file shows it holds ``items`` (False at the timeout).

        Parameters
        ----------
        items
            The mission expected.
        timeout_s
            Longest wait [s].

        """
        return wait_until_holds(str(self.out), items, timeout_s)

    def stop(self) -> int:
        """Kill the vehicle if it still runs, wait for it; return its exit status."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        for reader in self._readers:
            reader.join(timeout=5.0)
        self.proc.stdout.close()
        self.proc.stderr.close()
        return self.proc.returncode

    def __enter__(self) -> 'VehicleProcess':
        return self

    def __exit__(self, *_exc) -> None:
        self.stop()


def _forward_log(level, message: str, _file: Optional[str], _line: int) -> bool:
    """Send MAVSDK's log lines (info and above) to stderr, keeping stdout for our lines."""
    if int(level) >= 1:
        print(f'mavsdk [{level.name}]: {message}', file=sys.stderr, flush=True)
    return True


#: MAVLink component id of the vehicle's autopilot (MAV_COMP_ID_AUTOPILOT1).
_AUTOPILOT_COMPONENT = 1


def _problems(duration_s, expect_missions, linger_s, fly_period_s, sysid) -> list:
    """Return what is wrong with the arguments of :func:`run_vehicle`, one message each."""
    checks = (lambda: real(duration_s, 'duration_s', lo=0.0, lo_open=True, unit='s'),
              lambda: real(linger_s, 'linger_s', lo=0.0, unit='s'),
              lambda: real(fly_period_s, 'fly_period_s', lo=0.0, unit='s'),
              lambda: integer(expect_missions, 'expect_missions', lo=0),
              lambda: integer(sysid, 'sysid', lo=1, hi=255))
    problems = []
    for check in checks:
        try:
            check()
        except InvalidInputError as err:
            problems.append(f'vehicle: {err}')
    return problems


def run_vehicle(url: str, out_path: str, duration_s: float, expect_missions: int = 1,
                linger_s: float = 3.0, fly_period_s: float = 0.0, sysid: int = 1) -> int:
    """
    Run the vehicle until ``expect_missions`` missions arrived or ``duration_s`` passed.

    Parameters
    ----------
    url
        MAVSDK connection URL to listen on, e.g. 'udpin://127.0.0.1:14540'.
    out_path
        JSON file of the received missions (see the module docstring).
    duration_s
        Longest run [s], > 0.
    expect_missions
        Number of accepted (result SUCCESS) missions after which to stop, >= 0; 0: run for
        ``duration_s``.
    linger_s
        How long to go on serving after the last expected mission (and its flight) [s], >= 0.
    fly_period_s
        Complete the current item of an accepted mission every this many seconds [s], >= 0;
        0: do not fly.
    sysid
        The vehicle's MAVLink system id (1-255; its autopilot component is 1).

    Returns
    -------
    int
        0 once ``expect_missions`` missions were accepted (or, with 0, at ``duration_s``), 1
        if time ran out first, 2 if the arguments or the URL are invalid or ``out_path``
        cannot be written.

    """
    problems = _problems(duration_s, expect_missions, linger_s, fly_period_s, sysid)
    if problems:
        print('\n'.join(problems), file=sys.stderr, flush=True)
        return 2
    from mavsdk import Configuration, ConnectionResult, log_subscribe, Mavsdk
    from mavsdk.plugins.mission_raw_server.mission_raw_server import MissionRawServer

    deadline = time.monotonic() + duration_s
    events = queue.Queue()

    def on_mission(result, plan, _user_data) -> None:
        # MAVSDK's thread: copy the fields and hand them over; the main thread does the I/O.
        rows = [{name: getattr(item, name) for name in _ITEM_FIELDS}
                for item in plan.mission_items]
        events.put(('mission', result.name, rows))

    def on_current(item, _user_data) -> None:
        events.put(('current', item.seq, None))

    def on_clear(_mission_type, _user_data) -> None:
        events.put(('clear', None, None))

    log_subscribe(_forward_log)
    config = Configuration.create_manual(int(sysid), _AUTOPILOT_COMPONENT, True)
    mavsdk = Mavsdk(config)
    try:
        connection = mavsdk.add_any_connection(url)
        if connection != ConnectionResult.SUCCESS:
            print(f'vehicle: cannot listen on {url!r}: {connection.name}', file=sys.stderr,
                  flush=True)
            return 2
        server = MissionRawServer(mavsdk.server_component())
        server.subscribe_incoming_mission(on_mission)
        server.subscribe_current_item_changed(on_current)
        server.subscribe_clear_all(on_clear)
        record = {'format_version': RECEIVED_FORMAT_VERSION, 'url': url, 'missions': []}
        try:
            _write_atomically(out_path, record)
        except OSError as err:
            print(f'vehicle: cannot write {out_path!r}: {err}', file=sys.stderr, flush=True)
            return 2
        print(f'vehicle: listening on {url}', flush=True)
        accepted = 0
        to_fly = 0  # items of the accepted mission still to complete
        next_step = math.inf
        stop_at = deadline
        while True:
            now = time.monotonic()
            if now >= stop_at:
                break
            if now >= next_step:
                server.set_current_item_complete()
                to_fly -= 1
                next_step = now + fly_period_s if to_fly > 0 else math.inf
            try:
                kind, value, rows = events.get(timeout=max(0.0, min(stop_at, next_step) - now))
            except queue.Empty:
                kind = None
            if kind == 'mission':
                record['missions'].append(_mission_record(value, rows))
                _write_atomically(out_path, record)
                print(f'vehicle: mission {len(record["missions"])}: {len(rows)} items '
                      f'({value})', flush=True)
                if value == 'SUCCESS':
                    accepted += 1
                    to_fly = len(rows) if fly_period_s > 0.0 else 0
                    next_step = time.monotonic() + fly_period_s if to_fly else math.inf
            elif kind == 'current':
                print(f'vehicle: current item {value}', flush=True)
            elif kind == 'clear':
                to_fly, next_step = 0, math.inf
                print('vehicle: mission cleared', flush=True)
            if (expect_missions and accepted >= expect_missions and to_fly == 0
                    and stop_at == deadline):
                stop_at = min(deadline, time.monotonic() + linger_s)
        if expect_missions and accepted < expect_missions:
            print(f'vehicle: {accepted} of {expect_missions} missions within {duration_s:g} s',
                  flush=True)
            return 1
        return 0
    finally:
        # Releases the server plugin and its subscriptions too (MissionRawServer's own
        # unsubscribe_incoming_mission calls the wrong C function in mavsdk 4.1.0).
        mavsdk.destroy()
        config.destroy()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the simulated vehicle from the command line.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status of :func:`run_vehicle` (130 on Ctrl-C).

    """
    parser = argparse.ArgumentParser(
        prog='sim_vehicle',
        description='Simulated MAVLink vehicle (MAVSDK MissionRawServer) that records the '
                    'missions uploaded to it.')
    parser.add_argument('--url', default='udpin://127.0.0.1:14540',
                        help='MAVSDK connection URL to listen on (default: %(default)s)')
    parser.add_argument('--out', required=True,
                        help='JSON file the received missions are written to')
    parser.add_argument('--duration-s', type=float, default=60.0,
                        help='stop after this many seconds [s] (default: %(default)s)')
    parser.add_argument('--missions', type=int, default=1,
                        help='stop after this many accepted missions, 0: run for --duration-s '
                             '(default: %(default)s)')
    parser.add_argument('--linger-s', type=float, default=3.0,
                        help='go on serving this long after the last mission, e.g. for a '
                             'download [s] (default: %(default)s)')
    parser.add_argument('--fly-period-s', type=float, default=0.0,
                        help='complete the current item every this many seconds, 0: do not fly '
                             '[s] (default: %(default)s)')
    parser.add_argument('--sysid', type=int, default=1,
                        help='MAVLink system id of the vehicle (default: %(default)s)')
    args = parser.parse_args(argv)
    try:
        return run_vehicle(args.url, args.out, args.duration_s, args.missions, args.linger_s,
                           args.fly_period_s, args.sysid)
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
