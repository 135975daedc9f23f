"""
A real autopilot in the loop: find an ArduCopter or PX4 SITL, run it at a home, stop it.

Two autopilots, named as the mission profiles of ``core.mission``:

- ``'ardupilot'``: ArduCopter's SITL binary with its built-in multicopter physics
  (``--model +``). It is a TCP server: SERIAL0 on 5760 + 10 I for instance I (SERIAL1/2 on
  5762/5763 + 10 I, its RC input on UDP 5501 + 10 I), and it starts simulating only once a
  client connects to SERIAL0. Ground station URL ``tcp:127.0.0.1:<5760 + 10 I>``; system id 1
  whatever the instance. It binds all interfaces, and streams no telemetry but HEARTBEAT
  (and a few messages at boot) until asked (REQUEST_DATA_STREAM / SET_MESSAGE_INTERVAL).
- ``'px4'``: PX4's SITL with SIH, its own quadrotor physics (airframe 10040 sihsim_quadx, no
  Gazebo). Instance I binds UDP 18570 + I (the GCS link, which sends to 14550: the same port
  for every instance), 14580 + I (the offboard/API link, sending to 14540 + I), 14280 + I,
  13030 + I and 19450 + I (camera, gimbal and SIH display links); its system id is I + 1.
  Our ground station uses the per-instance API link: ``udpin:127.0.0.1:<14540 + I>``. That
  link carries the mission protocol, HEARTBEAT, MISSION_CURRENT, MISSION_ITEM_REACHED,
  GLOBAL_POSITION_INT, BATTERY_STATUS, EXTENDED_SYS_STATE, SYS_STATUS and HOME_POSITION
  without any request, at PX4's onboard rates in simulated time: at speed-up 10 some 4000
  messages per second, more than pymavlink parses (the kernel drops datagrams, a MISSION_ACK
  among them at times); MAV_CMD_SET_MESSAGE_INTERVAL with -1 turns the streams not needed
  off (ATTITUDE, HIGHRES_IMU, ODOMETRY, ...). PX4 sends its events as MAVLink EVENT
  messages rather than STATUSTEXT. SIH keeps the home in float32 parameters (within some
  0.3 m of the one given). Instances above 9 would share 14549, so PX4 instances are 0..9
  here. Start the SITL before opening its URL (that port counts as busy otherwise).

Where the SITL comes from (:func:`find_sitl`), the way autopilot users have one:

1. ``$ARDUPILOT_SITL_BIN``, the path of an arducopter binary / ``$PX4_SITL_DIR``, a folder
   with ``bin/px4`` and ``etc/`` (an unpacked px4-sitl, or a PX4 build folder
   ``build/px4_sitl_default``). A variable that is set but wrong is an error, not skipped.
2. ``<repo>/../shared/sitl`` (:func:`shared_sitl_dir`): its ``bin/arducopter``, or its
   ``px4-sitl-bin.tar.xz`` unpacked once into ``$XDG_CACHE_HOME/uav-planner/px4-sitl-<key>``
   (default ``~/.cache``; the key is a hash of the tarball's size and mtime).
3. The build output of a checkout: ``$ARDUPILOT_DIR/build/sitl/bin/arducopter`` /
   ``$PX4_DIR/build/px4_sitl_default``. With ``build=True`` (``--build``) the checkout is
   built first (``./waf configure --board sitl`` and ``./waf copter`` / ``make
   px4_sitl_default``, 10 to 16 minutes) and used whatever steps 1 and 2 would find.

ArduPilot also needs its SITL defaults, ``copter.parm``: ``$ARDUPILOT_SITL_DEFAULTS``, else
beside the binary (its folder or the one above), else in the checkout the binary was built
in, else ``../shared/sitl/copter.parm``, else ``$ARDUPILOT_DIR/Tools/autotest/
default_params/copter.parm``. When nothing is found, :class:`SitlNotFoundError` says how to
get one; :func:`sitl_missing_reason` gives that text to tests as a skip reason.

:class:`Sitl` runs one vehicle: a private working folder per run (ArduPilot writes
``eeprom.bin`` and its logs there, PX4 its parameters, dataman and ulog logs), its own process
group, stdout and stderr to ``sitl.log`` there. A free instance is picked unless one is given
(:func:`free_instance`: all its ports free, and for PX4 no server holding its lock
``/tmp/px4_lock-<I>``). :meth:`Sitl.start` returns once the SITL serves MAVLink (ArduPilot:
SERIAL0 listens; PX4: its start script ran and every link bound its port) and fails fast,
with the last lines of the log, if the process exits first. Whether the vehicle is ready to
fly (EKF, GPS, 'Ready for takeoff!') is for the caller (:meth:`Sitl.wait_log`, or the
MAVLink link). :meth:`Sitl.stop` sends SIGTERM to the group (ArduPilot ignores SIGINT once a
client is connected; both exit on SIGTERM), SIGKILL after a few seconds, and waits until no
process of the group is left.

Run from the command line (``scripts/sitl.sh`` sets up the environment first)::

    python -m uav_priority_planner.mavlink.sitl px4 --home 60.1699,24.9384,30
    python -m uav_priority_planner.mavlink.sitl ardupilot --plan plan.json --speedup 10

It prints the ``uav-planner upload`` URL and profile and runs until Ctrl-C or SIGTERM.
"""

import argparse
import atexit
import ctypes
from dataclasses import dataclass
import fcntl
import hashlib
import os
import pathlib
import re
import shutil
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from typing import Dict, List, Optional, Sequence, Tuple, Union

from ..core.errors import InvalidInputError, PlannerError
from ..core.mission import home_position, HomePosition
from ..core.validate import boolean, choice, integer, real

#: The autopilots, named as the mission profiles of ``core.mission``.
AUTOPILOTS = ('ardupilot', 'px4')

ENV_ARDUPILOT_BIN = 'ARDUPILOT_SITL_BIN'
ENV_ARDUPILOT_DEFAULTS = 'ARDUPILOT_SITL_DEFAULTS'
ENV_ARDUPILOT_DIR = 'ARDUPILOT_DIR'
ENV_PX4_SITL_DIR = 'PX4_SITL_DIR'
ENV_PX4_DIR = 'PX4_DIR'

#: Highest instance per autopilot (PX4 instances above 9 share the API link's port 14549).
MAX_INSTANCE = {'ardupilot': 99, 'px4': 9}

#: The PX4 airframe: SIH quadrotor X.
PX4_MODEL = 'sihsim_quadx'
PX4_AUTOSTART = 10040

#: Name of the process's stdout + stderr log in the working folder.
LOG_NAME = 'sitl.log'

_SHARED_TARBALL = 'px4-sitl-bin.tar.xz'
_AP_DEFAULTS_NAME = 'copter.parm'
_AP_CHECKOUT_BIN = ('build', 'sitl', 'bin', 'arducopter')
_AP_CHECKOUT_DEFAULTS = ('Tools', 'autotest', 'default_params', 'copter.parm')
_PX4_CHECKOUT_BUILD = ('build', 'px4_sitl_default')
_PX4_LOCK = '/tmp/px4_lock-{}'
_PX4_SOCK = '/tmp/px4-sock-{}'
_ANSI = re.compile(r'\x1b\[[0-9;]*[A-Za-z]')

#: Log lines after which a SITL counts as started (serving MAVLink).
_STARTED = {'ardupilot': re.compile(r'SERIAL0 on TCP port|Waiting for connection'),
            'px4': re.compile(r'Startup script returned successfully')}
#: Log lines of a start that failed on a port or an instance someone else holds.
_BUSY = {'ardupilot': re.compile(r'bind failed|Address already in use'),
         'px4': re.compile(r'already running for instance|bind failed|already occupied')}


class SitlNotFoundError(InvalidInputError):
    """No SITL of the autopilot was found, or a variable names a wrong one; says how to get one."""


class SitlError(PlannerError, RuntimeError):
    """A SITL failed to build or start, or died; the message holds the last lines of its log."""


@dataclass(frozen=True)
class SitlInstall:
    """
    A SITL found on this machine.

    Attributes
    ----------
    autopilot
        'ardupilot' or 'px4'.
    executable
        The arducopter binary, or PX4's ``bin/px4``.
    data
        ArduPilot: the defaults file (copter.parm); PX4: the ``etc`` folder (start scripts).
    source
        Where it was found, for messages ('$ARDUPILOT_SITL_BIN', '/work/shared/sitl', ...).

    """

    autopilot: str
    executable: pathlib.Path
    data: pathlib.Path
    source: str


def _check_autopilot(autopilot) -> str:
    return choice(autopilot, 'autopilot', AUTOPILOTS)


def _how_to_get(autopilot: str) -> str:
    """Return the ways to get a SITL of ``autopilot``, for the not-found message."""
    if autopilot == 'ardupilot':
        return (f'set ${ENV_ARDUPILOT_BIN} to an arducopter SITL binary (with its '
                f'{_AP_DEFAULTS_NAME} beside it or in ${ENV_ARDUPILOT_DEFAULTS}), or put '
                f'bin/arducopter and {_AP_DEFAULTS_NAME} in ../shared/sitl next to the '
                f'repository, or set ${ENV_ARDUPILOT_DIR} to an ArduPilot checkout and pass '
                'build=True (--build) to build it there (./waf configure --board sitl && '
                './waf copter, 10-16 minutes)')
    return (f'set ${ENV_PX4_SITL_DIR} to a folder with bin/px4 and etc/ (an unpacked px4-sitl, '
            'or a PX4 build folder build/px4_sitl_default), or put px4-sitl-bin.tar.xz in '
            f'../shared/sitl next to the repository, or set ${ENV_PX4_DIR} to a PX4-Autopilot '
            'checkout and pass build=True (--build) to build it there (make px4_sitl_default, '
            '10-16 minutes)')


def _not_found(autopilot: str, what: str) -> SitlNotFoundError:
    return SitlNotFoundError(f'no {autopilot} SITL: {what}; to get one, {_how_to_get(autopilot)}')


def shared_sitl_dir(starts: Optional[Sequence[Union[str, os.PathLike]]] = None
                    ) -> Optional[pathlib.Path]:
    """
    Return the shared SITL folder ``<repo>/../shared/sitl``, or None.

    Each start folder and each of its parents P is tried as ``P/../shared/sitl``, the first
    folder that exists wins.

    Parameters
    ----------
    starts
        Where to start (default: this module's folder, then the current working folder).

    """
    if starts is None:
        starts = [pathlib.Path(__file__).resolve().parent, pathlib.Path.cwd()]
    for start in starts:
        start = pathlib.Path(start).resolve()
        for parent in (start, *start.parents):
            candidate = parent / '..' / 'shared' / 'sitl'
            if candidate.is_dir():
                return candidate.resolve()
    return None


def px4_cache_root() -> pathlib.Path:
    """Return ``$XDG_CACHE_HOME/uav-planner`` (default ``~/.cache/uav-planner``)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return pathlib.Path(base) / 'uav-planner'


def _px4_dir_problem(folder: pathlib.Path) -> str:
    """Return what a PX4 SITL folder lacks ('' if it has bin/px4 and etc/)."""
    if not folder.is_dir():
        return f'{folder} is not a folder'
    if not os.access(folder / 'bin' / 'px4', os.X_OK) or not (folder / 'bin' / 'px4').is_file():
        return f'{folder} has no executable bin/px4'
    if not (folder / 'etc' / 'init.d-posix' / 'rcS').is_file():
        return f'{folder} has no etc/init.d-posix/rcS'
    return ''


def unpack_px4_tarball(tarball: Union[str, os.PathLike],
                       cache_root: Optional[Union[str, os.PathLike]] = None) -> pathlib.Path:
    """
    Return the folder where ``tarball`` (px4-sitl-bin.tar.xz) is unpacked, unpacking it once.

    The folder is ``<cache_root>/px4-sitl-<key>``, the key a hash of the tarball's size and
    mtime (a new tarball gets a new folder). It is unpacked into a temporary folder beside and
    renamed into place, so that a concurrent run sees it whole or not at all; the tarball's
    single top folder (px4-sitl) becomes the folder.

    Parameters
    ----------
    tarball
        The tarball of ``px4-sitl/bin/px4`` and ``px4-sitl/etc``.
    cache_root
        Where the folder goes (default :func:`px4_cache_root`).

    Raises
    ------
    SitlNotFoundError
        If the tarball cannot be read or holds no bin/px4 and etc/.

    """
    tarball = pathlib.Path(tarball)
    root = pathlib.Path(cache_root) if cache_root is not None else px4_cache_root()
    try:
        stat = tarball.stat()
    except OSError as err:
        raise _not_found('px4', f'cannot read {tarball}: {err}') from err
    key = hashlib.sha256(f'{stat.st_size}:{stat.st_mtime_ns}'.encode()).hexdigest()[:16]
    final = root / f'px4-sitl-{key}'
    if final.is_dir() and not _px4_dir_problem(final):
        return final
    try:
        root.mkdir(parents=True, exist_ok=True)
        if final.exists():              # an incomplete folder (removed by hand): redo it
            shutil.rmtree(final)
        tmp = pathlib.Path(tempfile.mkdtemp(prefix='.px4-sitl-unpack-', dir=root))
    except OSError as err:
        raise _not_found('px4', f'cannot unpack {tarball} into {root}: {err}') from err
    try:
        with tarfile.open(tarball, 'r:*') as tar:
            tar.extractall(tmp, filter='data')
        entries = list(tmp.iterdir())
        top = entries[0] if len(entries) == 1 and entries[0].is_dir() else tmp
        problem = _px4_dir_problem(top)
        if problem:
            raise _not_found('px4', f'{tarball} holds no PX4 SITL ({problem} once unpacked)')
        try:
            os.rename(top, final)
        except OSError:
            if _px4_dir_problem(final):   # not a concurrent unpack that won: a real error
                raise
    except (OSError, tarfile.TarError) as err:
        raise _not_found('px4', f'cannot unpack {tarball} into {root}: {err}') from err
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def _executable(path: pathlib.Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def _ardupilot_defaults(binary: pathlib.Path, shared: Optional[pathlib.Path]
                        ) -> Optional[pathlib.Path]:
    """Return the copter.parm to use with ``binary`` (module docstring), or None."""
    explicit = os.environ.get(ENV_ARDUPILOT_DEFAULTS)
    if explicit:
        path = pathlib.Path(explicit).expanduser()
        if not path.is_file():
            raise _not_found('ardupilot', f'${ENV_ARDUPILOT_DEFAULTS}={explicit} is not a file')
        return path.resolve()
    candidates = [binary.parent / _AP_DEFAULTS_NAME, binary.parent.parent / _AP_DEFAULTS_NAME]
    if len(binary.parents) >= 4:        # <checkout>/build/sitl/bin/arducopter
        candidates.append(binary.parents[3].joinpath(*_AP_CHECKOUT_DEFAULTS))
    if shared is not None:
        candidates.append(shared / _AP_DEFAULTS_NAME)
    checkout = os.environ.get(ENV_ARDUPILOT_DIR)
    if checkout:
        candidates.append(pathlib.Path(checkout).expanduser().joinpath(*_AP_CHECKOUT_DEFAULTS))
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    return None


def _run_build(autopilot: str, checkout: pathlib.Path) -> None:
    """Build the SITL in ``checkout`` (output to this process's stdout/stderr)."""
    steps = ([['./waf', 'configure', '--board', 'sitl'], ['./waf', 'copter']]
             if autopilot == 'ardupilot' else [['make', 'px4_sitl_default']])
    for step in steps:
        print(f'sitl: building in {checkout}: {" ".join(step)}', file=sys.stderr, flush=True)
        try:
            status = subprocess.call(step, cwd=checkout)
        except OSError as err:
            raise SitlError(f'cannot run {" ".join(step)} in {checkout}: {err}') from err
        if status != 0:
            raise SitlError(f'{" ".join(step)} failed (status {status}) in {checkout}')


def _from_checkout(autopilot: str, build: bool, shared: Optional[pathlib.Path]
                   ) -> Optional[SitlInstall]:
    """Return the SITL built in the checkout of ``$ARDUPILOT_DIR``/``$PX4_DIR`` (None: unset)."""
    var = ENV_ARDUPILOT_DIR if autopilot == 'ardupilot' else ENV_PX4_DIR
    value = os.environ.get(var)
    if not value:
        if build:
            raise _not_found(autopilot, f'build=True needs ${var} (a checkout to build in)')
        return None
    checkout = pathlib.Path(value).expanduser().resolve()
    marker = 'waf' if autopilot == 'ardupilot' else 'Makefile'
    if not (checkout / marker).is_file():
        raise _not_found(autopilot, f'${var}={value} is not a checkout (no {marker} there)')
    if autopilot == 'ardupilot':
        result = checkout.joinpath(*_AP_CHECKOUT_BIN)
        missing = not _executable(result)
    else:
        result = checkout.joinpath(*_PX4_CHECKOUT_BUILD)
        missing = bool(_px4_dir_problem(result))
    if build:
        _run_build(autopilot, checkout)
    elif missing:
        raise _not_found(autopilot, f'${var}={value} has no {result.relative_to(checkout)} yet: '
                         'pass build=True (--build) to build it (10-16 minutes)')
    source = f'${var} ({checkout})'
    if autopilot == 'ardupilot':
        if not _executable(result):
            raise SitlError(f'the build in {checkout} made no {result}')
        defaults = _ardupilot_defaults(result, shared)
        if defaults is None:
            raise _not_found('ardupilot', f'no {_AP_DEFAULTS_NAME} for {result}')
        return SitlInstall('ardupilot', result, defaults, source)
    problem = _px4_dir_problem(result)
    if problem:
        raise SitlError(f'the build in {checkout} made no PX4 SITL: {problem}')
    return SitlInstall('px4', result / 'bin' / 'px4', result / 'etc', source)


def find_sitl(autopilot: str, build: bool = False) -> SitlInstall:
    """
    Return the SITL of ``autopilot`` found as the module docstring says.

    Parameters
    ----------
    autopilot
        'ardupilot' or 'px4'.
    build
        Build it in the checkout of ``$ARDUPILOT_DIR`` / ``$PX4_DIR`` first (10-16 minutes)
        and use that.

    Raises
    ------
    SitlNotFoundError
        If none is found, or an environment variable names something that is not one; the
        message says how to get one.
    SitlError
        If the build fails.

    """
    autopilot = _check_autopilot(autopilot)
    boolean(build, 'build')
    shared = shared_sitl_dir()
    if build:
        return _from_checkout(autopilot, True, shared)
    if autopilot == 'ardupilot':
        value = os.environ.get(ENV_ARDUPILOT_BIN)
        if value:
            binary = pathlib.Path(value).expanduser()
            if not _executable(binary):
                raise _not_found('ardupilot', f'${ENV_ARDUPILOT_BIN}={value} is not an '
                                 'executable file')
            binary = binary.resolve()
            defaults = _ardupilot_defaults(binary, shared)
            if defaults is None:
                raise _not_found('ardupilot', f'no {_AP_DEFAULTS_NAME} for '
                                 f'${ENV_ARDUPILOT_BIN}={value}')
            return SitlInstall('ardupilot', binary, defaults, f'${ENV_ARDUPILOT_BIN}')
        if shared is not None and _executable(shared / 'bin' / 'arducopter') and (
                shared / _AP_DEFAULTS_NAME).is_file():
            return SitlInstall('ardupilot', shared / 'bin' / 'arducopter',
                               shared / _AP_DEFAULTS_NAME, str(shared))
    else:
        value = os.environ.get(ENV_PX4_SITL_DIR)
        if value:
            folder = pathlib.Path(value).expanduser()
            problem = _px4_dir_problem(folder)
            if problem:
                raise _not_found('px4', f'${ENV_PX4_SITL_DIR}={value}: {problem}')
            folder = folder.resolve()
            return SitlInstall('px4', folder / 'bin' / 'px4', folder / 'etc',
                               f'${ENV_PX4_SITL_DIR}')
        if shared is not None and (shared / _SHARED_TARBALL).is_file():
            folder = unpack_px4_tarball(shared / _SHARED_TARBALL)
            return SitlInstall('px4', folder / 'bin' / 'px4', folder / 'etc',
                               f'{shared / _SHARED_TARBALL} (unpacked in {folder})')
    found = _from_checkout(autopilot, False, shared)
    if found is None:
        raise _not_found(autopilot, 'none found')
    return found


def sitl_missing_reason(autopilot: str) -> str:
    """Return why no SITL of ``autopilot`` can be used ('' when one is found): a skip reason."""
    try:
        find_sitl(autopilot)
    except SitlNotFoundError as err:
        return str(err)
    return ''


def instance_ports(autopilot: str, instance: int) -> Tuple[Tuple[str, int], ...]:
    """
    Return the (protocol, port) pairs that instance ``instance`` needs free on this machine.

    ArduPilot: TCP 5760, 5762, 5763 and UDP 5501, each + 10 * instance. PX4: UDP 18570,
    14580, 14280, 13030, 19450 (bound by PX4) and 14540 (where our ground station listens),
    each + instance.

    Raises
    ------
    InvalidInputError
        If the autopilot or the instance is invalid.

    """
    autopilot = _check_autopilot(autopilot)
    i = integer(instance, 'instance', lo=0, hi=MAX_INSTANCE[autopilot])
    if autopilot == 'ardupilot':
        return (('tcp', 5760 + 10 * i), ('tcp', 5762 + 10 * i), ('tcp', 5763 + 10 * i),
                ('udp', 5501 + 10 * i))
    return tuple(('udp', base + i) for base in (18570, 14580, 14280, 13030, 19450, 14540))


def port_free(protocol: str, port: int) -> bool:
    """
    Return True if ``port`` can be bound on all interfaces now ('tcp' or 'udp').

    All interfaces, because both SITLs bind INADDR_ANY; TCP with SO_REUSEADDR as ArduPilot
    does, so that connections in TIME_WAIT of a stopped SITL do not count.
    """
    kind = socket.SOCK_STREAM if protocol == 'tcp' else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as sock:
        if protocol == 'tcp':
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(('0.0.0.0', port))
        except OSError:
            return False
    return True


def _px4_lock_holder(instance: int) -> str:
    """Return why PX4's lock or socket of ``instance`` stops a new server ('' if nothing)."""
    lock = _PX4_LOCK.format(instance)
    try:
        fd = os.open(lock, os.O_RDWR)
    except FileNotFoundError:
        fd = None
    except OSError as err:
        return f'cannot open {lock} ({err.strerror})'
    if fd is not None:
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.lockf(fd, fcntl.LOCK_UN)
        except OSError:
            return f'a PX4 server holds {lock}'
        finally:
            os.close(fd)
    sock = _PX4_SOCK.format(instance)
    try:
        owner = os.lstat(sock).st_uid
    except OSError:
        return ''
    if owner != os.getuid() and os.getuid() != 0:
        return f'{sock} belongs to another user'
    return ''


def instance_busy(autopilot: str, instance: int) -> str:
    """
    Return why ``instance`` cannot run now ('' if it can): a port in use, PX4's lock.

    Raises
    ------
    InvalidInputError
        If the autopilot or the instance is invalid.

    """
    busy = [f'{proto.upper()} port {port} in use'
            for proto, port in instance_ports(autopilot, instance) if not port_free(proto, port)]
    if autopilot == 'px4':
        holder = _px4_lock_holder(instance)
        if holder:
            busy.append(holder)
    return ', '.join(busy)


def free_instance(autopilot: str, first: int = 0) -> int:
    """
    Return the lowest instance >= ``first`` that :func:`instance_busy` finds free.

    Raises
    ------
    SitlError
        If every instance up to :data:`MAX_INSTANCE` is busy.

    """
    autopilot = _check_autopilot(autopilot)
    first = integer(first, 'first', lo=0)
    for instance in range(first, MAX_INSTANCE[autopilot] + 1):
        if not instance_busy(autopilot, instance):
            return instance
    raise SitlError(f'no free {autopilot} instance in {first}..{MAX_INSTANCE[autopilot]}')


def sitl_url(autopilot: str, instance: int) -> str:
    """Return the pymavlink URL of instance ``instance`` ('tcp:127.0.0.1:5760' for 0)."""
    autopilot = _check_autopilot(autopilot)
    i = integer(instance, 'instance', lo=0, hi=MAX_INSTANCE[autopilot])
    if autopilot == 'ardupilot':
        return f'tcp:127.0.0.1:{5760 + 10 * i}'
    return f'udpin:127.0.0.1:{14540 + i}'


def sitl_system_id(autopilot: str, instance: int) -> int:
    """Return the MAVLink system id of instance ``instance`` (ArduPilot 1, PX4 instance + 1)."""
    autopilot = _check_autopilot(autopilot)
    i = integer(instance, 'instance', lo=0, hi=MAX_INSTANCE[autopilot])
    return 1 if autopilot == 'ardupilot' else i + 1


def _decimal(value: float, digits: int) -> str:
    """Return ``value`` in fixed-point notation without trailing zeros (for bc and atof)."""
    text = f'{value:.{digits}f}'
    return text.rstrip('0').rstrip('.') if '.' in text else text


def sitl_command(install: SitlInstall, home: HomePosition, speedup: float, instance: int,
                 heading_deg: float, workdir: Union[str, os.PathLike]
                 ) -> Tuple[List[str], Dict[str, str]]:
    """
    Return the command line and the environment variables to add of one SITL run.

    ArduPilot: ``<bin> --model + --speedup S --defaults <copter.parm> -I<I> -w --home
    LAT,LON,ALT,HEADING`` (-w: fresh parameters and mission). PX4: ``<bin/px4> <etc> -d -i I
    -w <workdir>`` with PX4_SIM_MODEL, PX4_SYS_AUTOSTART, PX4_SIM_SPEED_FACTOR and
    PX4_HOME_LAT/LON/ALT.
    """
    lat, lon = _decimal(home.lat_deg, 9), _decimal(home.lon_deg, 9)
    alt = _decimal(home.alt_amsl_m, 3)
    if install.autopilot == 'ardupilot':
        return ([str(install.executable), '--model', '+', '--speedup', _decimal(speedup, 6),
                 '--defaults', str(install.data), f'-I{instance}', '-w', '--home',
                 f'{lat},{lon},{alt},{_decimal(heading_deg, 6)}'], {})
    env = {'PX4_SIM_MODEL': PX4_MODEL, 'PX4_SYS_AUTOSTART': str(PX4_AUTOSTART),
           'PX4_SIM_SPEED_FACTOR': _decimal(speedup, 6), 'PX4_HOME_LAT': lat,
           'PX4_HOME_LON': lon, 'PX4_HOME_ALT': alt}
    return ([str(install.executable), str(install.data), '-d', '-i', str(instance), '-w',
             str(workdir)], env)


def home_from_plan(plan) -> HomePosition:
    """
    Return the home of a SITL flying ``plan``: its charging station.

    That is the mission's own home (:func:`core.mission.home_position`: the station's
    latitude and longitude in degE7, altitude AMSL the origin's altitude plus the station's
    z), so that the vehicle boots where the mission's altitudes are relative to.

    Raises
    ------
    InvalidInputError
        If the plan makes no mission (its station is not finite, too few waypoints).

    """
    return home_position(plan)


# Sitls started and not stopped yet, stopped at interpreter exit.
_RUNNING = set()
_RUNNING_LOCK = threading.Lock()
_PR_SET_PDEATHSIG = 1
_libc_prctl = None


def _stop_all() -> None:
    with _RUNNING_LOCK:
        running = list(_RUNNING)
    for sitl in running:
        try:
            sitl.stop()
        except Exception as err:        # stop the others all the same
            print(f'sitl: cannot stop {sitl!r}: {err}', file=sys.stderr)


atexit.register(_stop_all)


def _die_with_parent_hook():
    """Return a preexec_fn that makes the child get SIGTERM when its parent thread ends."""
    global _libc_prctl
    if _libc_prctl is None:             # loaded here, in the parent, never in the child
        _libc_prctl = ctypes.CDLL(None, use_errno=True).prctl
    prctl, parent = _libc_prctl, os.getpid()

    def hook() -> None:
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:      # the parent died before prctl took effect
            os._exit(1)
    return hook


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _end_group(proc: subprocess.Popen, pgid: int, timeout_s: float) -> None:
    """Stop ``proc`` and every process of its group: SIGTERM, SIGKILL after ``timeout_s``."""
    if proc.poll() is None:
        _signal_group(pgid, signal.SIGTERM)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            _signal_group(pgid, signal.SIGKILL)
            proc.wait(timeout=max(timeout_s, 5.0))
    # Whatever the leader left behind in its group (PX4's shell and client processes).
    deadline = time.monotonic() + max(timeout_s, 5.0)
    if _group_alive(pgid):
        _signal_group(pgid, signal.SIGKILL)
        while _group_alive(pgid):
            if time.monotonic() > deadline:
                raise SitlError(f'process group {pgid} still has processes after SIGKILL')
            time.sleep(0.02)


class Sitl:
    """
    One SITL vehicle as a process group; a context manager (``with Sitl(...) as sitl:``).

    Parameters
    ----------
    autopilot
        'ardupilot' (ArduCopter) or 'px4' (PX4 SIH quadrotor).
    home
        Where the vehicle boots (the charging station; altitude AMSL).
    speedup
        Simulated time per wall time, in [0.01, 100].
    instance
        The instance, 0..:data:`MAX_INSTANCE`; None: the first free one at :meth:`start` (if
        another process takes it first, the next free one, three tries at most).
    workdir
        The working folder (created if missing, kept); None: a new temporary folder per run.
    heading_deg
        Initial heading [deg] in [0, 360), ArduPilot only (PX4 SIH boots facing north: 0).
    build
        Build the SITL from the checkout first (:func:`find_sitl`).
    keep_workdir
        Keep the temporary working folder after :meth:`stop`. It is kept anyway when the
        SITL failed to start or died (its log tells why); a ``workdir`` given is always kept.
    start_timeout_s
        Bound of :meth:`start`'s wait for the SITL to serve MAVLink [s], > 0.
    install
        The SITL to run (default: :func:`find_sitl` at :meth:`start`).
    die_with_parent
        Make the SITL get SIGTERM when the thread that started it ends, so that a killed
        caller leaves no SITL running (Linux PR_SET_PDEATHSIG); start it from a thread that
        outlives it.

    Raises
    ------
    InvalidInputError
        If an argument is invalid (the message names it).

    """

    #: How long :meth:`stop` waits after SIGTERM before SIGKILL [s].
    STOP_TIMEOUT_S = 5.0

    def __init__(self, autopilot: str, home: HomePosition, speedup: float = 10.0,
                 instance: Optional[int] = None,
                 workdir: Optional[Union[str, os.PathLike]] = None, heading_deg: float = 0.0,
                 *, build: bool = False, keep_workdir: bool = False,
                 start_timeout_s: float = 30.0, install: Optional[SitlInstall] = None,
                 die_with_parent: bool = True) -> None:
        self.autopilot = _check_autopilot(autopilot)
        if not isinstance(home, HomePosition):
            raise InvalidInputError(f'home must be a HomePosition, got {home!r}')
        self.home = home
        self.speedup = real(speedup, 'speedup', lo=0.01, hi=100.0)
        self._want_instance = (None if instance is None else
                               integer(instance, 'instance', lo=0,
                                       hi=MAX_INSTANCE[self.autopilot]))
        self.heading_deg = real(heading_deg, 'heading_deg', lo=0.0, hi=360.0, hi_open=True,
                                unit='deg')
        if self.autopilot == 'px4' and self.heading_deg != 0.0:
            raise InvalidInputError(f'heading_deg must be 0 for px4 (PX4 SIH boots facing '
                                    f'north), got {heading_deg!r}')
        if workdir is not None and not isinstance(workdir, (str, os.PathLike)):
            raise InvalidInputError(f'workdir must be a path, got {workdir!r}')
        if workdir is not None and os.path.exists(workdir) and not os.path.isdir(workdir):
            raise InvalidInputError(f'workdir must be a folder, got {os.fspath(workdir)!r} '
                                    '(a file)')
        self._workdir_arg = None if workdir is None else pathlib.Path(workdir)
        self._build = boolean(build, 'build')
        self._keep = boolean(keep_workdir, 'keep_workdir')
        self._start_timeout_s = real(start_timeout_s, 'start_timeout_s', lo=0.0, lo_open=True,
                                     unit='s')
        if install is not None and (not isinstance(install, SitlInstall)
                                    or install.autopilot != self.autopilot):
            raise InvalidInputError(f'install must be a {self.autopilot} SitlInstall, '
                                    f'got {install!r}')
        self._install = install
        self._die_with_parent = boolean(die_with_parent, 'die_with_parent')
        self._instance = self._want_instance
        self._workdir = None
        self._temp = False
        self._proc = None
        self._pgid = None
        self._stopped = False
        self._failed = False
        self._startup_s = None
        self._launched_at = 0.0

    # -- what the caller reads ------------------------------------------------------------

    @property
    def profile(self) -> str:
        """Return the mission profile of ``core.mission`` of this autopilot (its name)."""
        return self.autopilot

    @property
    def instance(self) -> Optional[int]:
        """Return the SITL instance number (None until :meth:`start` picks one)."""
        return self._instance

    def _need_instance(self) -> int:
        if self._instance is None:
            raise SitlError('the instance is picked at start(): start the SITL first')
        return self._instance

    @property
    def url(self) -> str:
        """Return the pymavlink URL our ground station uses (:func:`sitl_url`)."""
        return sitl_url(self.autopilot, self._need_instance())

    @property
    def system_id(self) -> int:
        """Return the vehicle's MAVLink system id (:func:`sitl_system_id`)."""
        return sitl_system_id(self.autopilot, self._need_instance())

    @property
    def ports(self) -> Tuple[Tuple[str, int], ...]:
        """Return the (protocol, port) pairs of the instance (:func:`instance_ports`)."""
        return instance_ports(self.autopilot, self._need_instance())

    @property
    def workdir(self) -> Optional[pathlib.Path]:
        """Return the working folder of the run (None before :meth:`start`)."""
        return self._workdir

    @property
    def log_path(self) -> Optional[pathlib.Path]:
        """Return the path of the SITL's stdout + stderr log (None before :meth:`start`)."""
        return None if self._workdir is None else self._workdir / LOG_NAME

    @property
    def install(self) -> Optional[SitlInstall]:
        """Return the SITL that runs (None before :meth:`start` unless given)."""
        return self._install

    @property
    def pid(self) -> Optional[int]:
        """Return the SITL's process id, which is its process group id too; None before a start."""
        return None if self._proc is None else self._proc.pid

    @property
    def running(self) -> bool:
        """Return whether the SITL process is running."""
        return self._proc is not None and self._proc.poll() is None

    @property
    def returncode(self) -> Optional[int]:
        """Return the exit status once the process ended (negative: killed by that signal)."""
        return None if self._proc is None else self._proc.poll()

    @property
    def startup_s(self) -> Optional[float]:
        """Return the wall time [s] from the launch until the SITL served MAVLink."""
        return self._startup_s

    def log_text(self) -> str:
        """Return the log so far, colour codes removed ('' before :meth:`start`)."""
        if self.log_path is None:
            return ''
        try:
            raw = self.log_path.read_bytes()
        except OSError:
            return ''
        return _ANSI.sub('', raw.decode('utf-8', errors='replace'))

    def log_tail(self, lines: int = 20) -> str:
        """Return the last ``lines`` lines of the log."""
        return '\n'.join(self.log_text().splitlines()[-lines:])

    # -- start ----------------------------------------------------------------------------

    def start(self) -> 'Sitl':
        """
        Launch the SITL and return once it serves MAVLink at :attr:`url`.

        Raises
        ------
        SitlNotFoundError
            If no SITL is found (:func:`find_sitl`).
        InvalidInputError
            If the instance given is busy (the message says why).
        SitlError
            If the process exits or does not serve MAVLink within ``start_timeout_s`` (the
            message holds the last lines of its log; the SITL is stopped, its folder kept).

        """
        if self._proc is not None:
            raise SitlError('a Sitl starts once: make a new one')
        if self._install is None:
            self._install = find_sitl(self.autopilot, build=self._build)
        if self._want_instance is not None:
            busy = instance_busy(self.autopilot, self._want_instance)
            if busy:
                raise InvalidInputError(f'instance {self._want_instance} of {self.autopilot} '
                                        f'is busy ({busy}): give another instance, or None to '
                                        'pick a free one')
        if self._workdir_arg is None:
            self._workdir = pathlib.Path(tempfile.mkdtemp(prefix=f'sitl-{self.autopilot}-'))
            self._temp = True
        else:
            try:
                self._workdir_arg.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise InvalidInputError(f'workdir {str(self._workdir_arg)!r} cannot be made: '
                                        f'{err}') from err
            self._workdir = self._workdir_arg.resolve()
        first = 0
        for attempt in range(3):
            try:
                instance = self._want_instance
                if instance is None:
                    instance = free_instance(self.autopilot, first)
                self._instance = instance
                self._launch(instance)
                busy = self._wait_started()
            except BaseException:
                self._failed = True
                if self._proc is None:
                    if self._temp:          # nothing ran: nothing to keep
                        shutil.rmtree(self._workdir, ignore_errors=True)
                else:
                    self.stop()
                raise
            if busy is None:
                return self
            # Someone took the instance between the check and the launch: try the next one.
            self._end_attempt()
            if self._want_instance is not None or attempt == 2:
                break
            first = instance + 1
        self._failed = True
        self._stopped = True
        raise SitlError(f'{self.autopilot} SITL instance {self._instance} could not take its '
                        f'ports ({busy}); its log {self.log_path} ends:\n{self.log_tail()}')

    def _launch(self, instance: int) -> None:
        argv, extra = sitl_command(self._install, self.home, self.speedup, instance,
                                   self.heading_deg, self._workdir)
        env = dict(os.environ)
        env.update(extra)
        with open(self.log_path, 'wb') as log:
            log.write(f'# {" ".join(argv)}\n'.encode())
            if extra:
                log.write(('# ' + ' '.join(f'{k}={v}' for k, v in extra.items()) + '\n')
                          .encode())
            log.flush()
            try:
                self._proc = subprocess.Popen(
                    argv, cwd=self._workdir, env=env, stdin=subprocess.DEVNULL, stdout=log,
                    stderr=subprocess.STDOUT, start_new_session=True,
                    preexec_fn=_die_with_parent_hook() if self._die_with_parent else None)
            except OSError as err:
                raise SitlError(f'cannot run {argv[0]}: {err}') from err
        self._pgid = self._proc.pid         # start_new_session: the leader of its group
        self._stopped = False
        with _RUNNING_LOCK:
            _RUNNING.add(self)
        self._launched_at = time.monotonic()

    def _end_attempt(self) -> None:
        """Reap a start attempt that failed on a busy port (the process has exited)."""
        _end_group(self._proc, self._pgid, self.STOP_TIMEOUT_S)
        with _RUNNING_LOCK:
            _RUNNING.discard(self)

    def _wait_started(self) -> Optional[str]:
        """
        Wait until the SITL serves MAVLink; return None, or the busy log line of a lost race.

        Raises
        ------
        SitlError
            If the process exits for another reason, or the time is up.

        """
        deadline = self._launched_at + self._start_timeout_s
        started, busy = _STARTED[self.autopilot], _BUSY[self.autopilot]
        px4 = self.autopilot == 'px4'
        while True:
            exited = self._proc.poll() is not None
            text = self.log_text()
            found = busy.search(text)
            if found and (exited or px4):   # PX4 would run on without that link
                _end_group(self._proc, self._pgid, self.STOP_TIMEOUT_S)
                return _line_of(text, found)
            if exited:
                raise SitlError(f'{self.autopilot} SITL exited during start-up (status '
                                f'{self._proc.returncode}); its log {self.log_path} '
                                f'ends:\n{self.log_tail()}')
            if not found and started.search(text):
                if px4:
                    self._check_px4_links(text)
                self._startup_s = time.monotonic() - self._launched_at
                return None
            if time.monotonic() > deadline:
                raise SitlError(f'{self.autopilot} SITL did not serve MAVLink within '
                                f'{self._start_timeout_s:g} s; its log {self.log_path} ends:\n'
                                f'{self.log_tail()}')
            time.sleep(0.05)

    def _check_px4_links(self, text: str) -> None:
        local, remote = 14580 + self._instance, 14540 + self._instance
        if f'udp port {local} remote port {remote}' not in text:
            raise SitlError(f'PX4 started no API link from UDP {local} to {remote}; its log '
                            f'{self.log_path} ends:\n{self.log_tail()}')

    def wait_log(self, pattern: str, timeout_s: float) -> str:
        """
        Return the first log line (since the start) that matches the regular expression.

        Parameters
        ----------
        pattern
            A regular expression, e.g. 'Ready for takeoff' (PX4 prints it when it can fly).
        timeout_s
            Longest wait [s], >= 0.

        Raises
        ------
        TimeoutError
            If no line matched within ``timeout_s``.
        SitlError
            If the SITL is not running, or exits first.

        """
        regex = re.compile(pattern)
        timeout_s = real(timeout_s, 'timeout_s', lo=0.0, unit='s')
        if self._proc is None:
            raise SitlError('the SITL is not started')
        deadline = time.monotonic() + timeout_s
        while True:
            exited = self._proc.poll() is not None
            text = self.log_text()
            found = regex.search(text)
            if found:
                return _line_of(text, found)
            if exited:
                raise SitlError(f'{self.autopilot} SITL exited (status {self._proc.returncode})'
                                f' before a line matching {pattern!r}; its log ends:\n'
                                f'{self.log_tail()}')
            if time.monotonic() >= deadline:
                raise TimeoutError(f'no log line matching {pattern!r} within {timeout_s:g} s; '
                                   f'the log of {self.autopilot} SITL ends:\n{self.log_tail()}')
            time.sleep(0.05)

    # -- stop -----------------------------------------------------------------------------

    def stop(self, timeout_s: Optional[float] = None) -> Optional[int]:
        """
        Stop the SITL and every process of its group; return its exit status (idempotent).

        SIGTERM to the group, SIGKILL after ``timeout_s``, then a wait until the group is
        empty. A temporary working folder is removed unless ``keep_workdir`` or the SITL
        failed (it exited before this call, or :meth:`start` failed).

        Parameters
        ----------
        timeout_s
            Wait after SIGTERM [s] (default :attr:`STOP_TIMEOUT_S`).

        Raises
        ------
        SitlError
            If processes of the group survive SIGKILL (not seen in practice).

        """
        if self._proc is None:
            return None
        wait = self.STOP_TIMEOUT_S if timeout_s is None else real(timeout_s, 'timeout_s',
                                                                  lo=0.0, unit='s')
        if not self._stopped:
            if self._proc.poll() is not None:
                self._failed = True         # it died by itself: keep its log
            _end_group(self._proc, self._pgid, wait)   # interrupted: a later stop() retries
            self._stopped = True
            with _RUNNING_LOCK:
                _RUNNING.discard(self)
            if self._temp and not self._keep and not self._failed:
                shutil.rmtree(self._workdir, ignore_errors=True)
        return self._proc.returncode

    def __enter__(self) -> 'Sitl':
        if self._proc is None:
            self.start()
        return self

    def __exit__(self, *_exc) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = ('not started' if self._proc is None else
                 'running' if self.running else f'exited {self._proc.returncode}')
        return (f'Sitl({self.autopilot!r}, instance={self._instance}, pid={self.pid}, '
                f'{state})')


def _line_of(text: str, match: re.Match) -> str:
    """Return the whole line of ``text`` that holds ``match``."""
    start = text.rfind('\n', 0, match.start()) + 1
    end = text.find('\n', match.end())
    return text[start:end if end >= 0 else len(text)].strip()


# -- command line -------------------------------------------------------------------------

def _home_arg(text: str) -> HomePosition:
    parts = text.split(',')
    if len(parts) != 3:
        raise InvalidInputError(f'--home must be LAT,LON,ALT_AMSL (degrees, metres), '
                                f'got {text!r}')
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InvalidInputError(f'--home must be three numbers LAT,LON,ALT_AMSL, '
                                f'got {text!r}') from None
    return HomePosition(*values)


def _raise_interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run a SITL from the command line until Ctrl-C or SIGTERM.

    Parameters
    ----------
    argv
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 once stopped by Ctrl-C or SIGTERM, 2 for bad arguments or no SITL found, 1 if the
        SITL failed to build or start or died, 130 if interrupted before it ran.

    """
    parser = argparse.ArgumentParser(
        prog='sitl',
        description='Run an ArduCopter or PX4 (SIH) SITL at a home position and print the '
                    'URL and profile to upload missions to it; Ctrl-C stops it.',
        epilog=f'Where the SITL comes from: ${ENV_ARDUPILOT_BIN} / ${ENV_PX4_SITL_DIR}, else '
               f'../shared/sitl next to the repository, else the build in ${ENV_ARDUPILOT_DIR}'
               f' / ${ENV_PX4_DIR} (--build builds it first).')
    parser.add_argument('autopilot', choices=AUTOPILOTS)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument('--home', metavar='LAT,LON,ALT_AMSL',
                       help='home position: degrees, degrees, metres above mean sea level')
    where.add_argument('--plan', help='plan JSON whose charging station is the home')
    parser.add_argument('--heading-deg', type=float, default=0.0,
                        help='initial heading [deg] (ArduPilot only; default 0: north)')
    parser.add_argument('--speedup', type=float, default=10.0,
                        help='simulated time per wall time (default %(default)s)')
    parser.add_argument('--instance', type=int,
                        help='SITL instance (default: the first free one)')
    parser.add_argument('--workdir', help='working folder (default: a new temporary one, '
                                          'removed at the end unless --keep-workdir)')
    parser.add_argument('--keep-workdir', action='store_true',
                        help='keep the temporary working folder (logs) at the end')
    parser.add_argument('--build', action='store_true',
                        help=f'build the SITL in ${ENV_ARDUPILOT_DIR} / ${ENV_PX4_DIR} first '
                             '(10-16 minutes)')
    parser.add_argument('--start-timeout-s', type=float, default=60.0,
                        help='bound of the start-up [s] (default %(default)s)')
    args = parser.parse_args(argv)
    try:
        if args.plan is not None:
            from ..core.plan import Plan
            try:
                plan = Plan.read_json(args.plan)
            except (OSError, ValueError, KeyError, TypeError) as err:
                raise InvalidInputError(f'cannot read plan {args.plan!r}: {err}') from err
            home = home_from_plan(plan)
        else:
            home = _home_arg(args.home)
        sitl = Sitl(args.autopilot, home, args.speedup, args.instance, args.workdir,
                    args.heading_deg, build=args.build, keep_workdir=args.keep_workdir,
                    start_timeout_s=args.start_timeout_s)
    except InvalidInputError as err:
        print(f'sitl: {err}', file=sys.stderr, flush=True)
        return 2
    previous_int = signal.getsignal(signal.SIGINT)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    running = False
    try:
        sitl.start()
        running = True
        print(f'sitl: {args.autopilot} SITL instance {sitl.instance} runs (pid {sitl.pid}, '
              f'{sitl.install.source}), home {home.lat_deg:.7f},{home.lon_deg:.7f},'
              f'{home.alt_amsl_m:.2f} m AMSL, speed-up {sitl.speedup:g}, started in '
              f'{sitl.startup_s:.1f} s', flush=True)
        print(f'sitl: log {sitl.log_path}', flush=True)
        print(f'sitl: url {sitl.url} profile {sitl.profile} system id {sitl.system_id}',
              flush=True)
        print(f'sitl: uav-planner upload --profile {sitl.profile} --url {sitl.url} '
              '--plan PLAN.json [--map ...]', flush=True)
        if args.autopilot == 'ardupilot':
            print('sitl: ArduPilot simulates once a client connects to the url', flush=True)
        ready = args.autopilot != 'px4'
        print('sitl: Ctrl-C stops it', flush=True)
        while sitl.running:
            if not ready and re.search('Ready for takeoff', sitl.log_text()):
                print('sitl: PX4 is ready for takeoff', flush=True)
                ready = True
            time.sleep(0.2)
        print(f'sitl: the SITL exited (status {sitl.returncode}); its log '
              f'{sitl.log_path} ends:\n{sitl.log_tail()}', file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        return 0 if running else 130
    except InvalidInputError as err:        # SitlNotFoundError too
        print(f'sitl: {err}', file=sys.stderr, flush=True)
        return 2
    except SitlError as err:
        print(f'sitl: {err}', file=sys.stderr, flush=True)
        return 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)    # no second interrupt mid-stop
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            status = sitl.stop()
            if running and status is not None:
                print(f'sitl: stopped (status {status})', flush=True)
        finally:
            signal.signal(signal.SIGINT, previous_int)
            signal.signal(signal.SIGTERM, previous)


if __name__ == '__main__':
    sys.exit(main())
