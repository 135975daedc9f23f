"""
The SITL launcher: where a SITL is found, its arguments, its process group; real SITL runs.

The pure tests always run: fake SITLs (shell scripts) in tmp_path stand in for the autopilots,
the environment variables and the shared folder are set with monkeypatch. The real tests start
the ArduCopter and PX4 SITLs that :func:`find_sitl` finds (``../shared/sitl`` on the project's
machines) and skip with :func:`sitl_missing_reason` where there are none. Every wait is bounded
and every SITL is stopped by its context manager, also when a test fails.
"""

import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import tarfile
import time

import pytest
from sample_plans import make_plan, tiny_plan
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.mission import home_position, HomePosition
from uav_priority_planner.core.plan import Plan, Waypoint
from uav_priority_planner.mavlink import sitl as sitl_module
from uav_priority_planner.mavlink.sitl import (
    find_sitl, free_instance, home_from_plan, instance_busy, instance_ports, main, port_free,
    shared_sitl_dir, Sitl, sitl_command, sitl_missing_reason, sitl_system_id, sitl_url,
    SitlError, SitlInstall, SitlNotFoundError)

HOME = HomePosition(60.1699, 24.9384, 30.0)
ENV_VARS = ('ARDUPILOT_SITL_BIN', 'ARDUPILOT_SITL_DEFAULTS', 'ARDUPILOT_DIR', 'PX4_SITL_DIR',
            'PX4_DIR')
#: The package source, for a child Python process that imports it.
SOURCE = str(pathlib.Path(sitl_module.__file__).resolve().parents[2])


def script(path: pathlib.Path, body: str) -> pathlib.Path:
    """Write an executable shell script at ``path`` (a fake SITL, a fake build tool)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('#!/bin/sh\n' + body + '\n')
    path.chmod(0o755)
    return path


def fake_px4_dir(folder: pathlib.Path, body: str = 'exec sleep 30') -> pathlib.Path:
    """Make a folder with bin/px4 (a script) and etc/init.d-posix/rcS, as px4-sitl has."""
    script(folder / 'bin' / 'px4', body)
    rcs = folder / 'etc' / 'init.d-posix' / 'rcS'
    rcs.parent.mkdir(parents=True, exist_ok=True)
    rcs.write_text('#!/bin/sh\n')
    return folder


def fake_install(tmp_path: pathlib.Path, autopilot: str, body: str) -> SitlInstall:
    """Return an install whose executable is a script with ``body``."""
    if autopilot == 'ardupilot':
        parm = tmp_path / 'fake' / 'copter.parm'
        parm.parent.mkdir(parents=True, exist_ok=True)
        parm.write_text('FRAME_CLASS 1\n')
        return SitlInstall('ardupilot', script(tmp_path / 'fake' / 'arducopter', body), parm,
                           'test')
    folder = fake_px4_dir(tmp_path / 'fake-px4', body)
    return SitlInstall('px4', folder / 'bin' / 'px4', folder / 'etc', 'test')


def group_gone(pgid: int, timeout_s: float = 5.0) -> bool:
    """Return True once process group ``pgid`` has no process left (False at the timeout)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)


@pytest.fixture
def no_sitl(monkeypatch, tmp_path):
    """No SITL variable set, no shared folder, the PX4 cache in tmp_path."""
    for var in ENV_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sitl_module, 'shared_sitl_dir', lambda starts=None: None)
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'cache'))
    return monkeypatch


def fake_shared(monkeypatch, folder: pathlib.Path) -> pathlib.Path:
    """Make ``folder`` the shared SITL folder."""
    folder.mkdir(parents=True, exist_ok=True)
    monkeypatch.setattr(sitl_module, 'shared_sitl_dir', lambda starts=None: folder)
    return folder


# -- arguments ---------------------------------------------------------------------------

@pytest.mark.parametrize('args, kwargs, match', [
    (('apm', HOME), {}, "autopilot must be one of 'ardupilot', 'px4', got 'apm'"),
    (('px4', (60.0, 24.0, 3.0)), {}, 'home must be a HomePosition'),
    (('px4', HOME), {'speedup': 0.0}, r'speedup must be a finite number in \[0.01, 100\]'),
    (('px4', HOME), {'speedup': float('nan')}, 'speedup must be a finite number'),
    (('px4', HOME), {'speedup': True}, 'speedup must be a finite number'),
    (('ardupilot', HOME), {'instance': -1}, r'instance must be an integer in \[0, 99\]'),
    (('ardupilot', HOME), {'instance': 1.0}, r'instance must be an integer in \[0, 99\]'),
    (('px4', HOME), {'instance': 10}, r'instance must be an integer in \[0, 9\], got 10'),
    (('ardupilot', HOME), {'heading_deg': 360.0}, r'heading_deg must be a finite number in'),
    (('px4', HOME), {'heading_deg': 90.0}, 'heading_deg must be 0 for px4'),
    (('px4', HOME), {'workdir': 3}, 'workdir must be a path, got 3'),
    (('px4', HOME), {'start_timeout_s': 0.0}, 'start_timeout_s must be a finite number > 0'),
    (('px4', HOME), {'keep_workdir': 'yes'}, "keep_workdir must be true or false, got 'yes'"),
    (('px4', HOME), {'build': 1}, 'build must be true or false, got 1'),
])
def test_invalid_arguments_are_named(args, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        Sitl(*args, **kwargs)


def test_workdir_that_is_a_file_and_install_of_the_other_autopilot(tmp_path):
    a_file = tmp_path / 'file'
    a_file.write_text('')
    with pytest.raises(InvalidInputError, match='workdir must be a folder'):
        Sitl('ardupilot', HOME, workdir=a_file)
    px4 = fake_install(tmp_path, 'px4', 'exit 0')
    with pytest.raises(InvalidInputError, match='install must be a ardupilot SitlInstall'):
        Sitl('ardupilot', HOME, install=px4)


def test_urls_ports_and_system_ids_per_instance():
    assert sitl_url('ardupilot', 0) == 'tcp:127.0.0.1:5760'
    assert sitl_url('ardupilot', 3) == 'tcp:127.0.0.1:5790'
    assert sitl_url('px4', 0) == 'udpin:127.0.0.1:14540'
    assert sitl_url('px4', 7) == 'udpin:127.0.0.1:14547'
    assert [sitl_system_id('ardupilot', i) for i in (0, 4)] == [1, 1]
    assert [sitl_system_id('px4', i) for i in (0, 4)] == [1, 5]
    assert instance_ports('ardupilot', 2) == (('tcp', 5780), ('tcp', 5782), ('tcp', 5783),
                                              ('udp', 5521))
    assert instance_ports('px4', 2) == (('udp', 18572), ('udp', 14582), ('udp', 14282),
                                        ('udp', 13032), ('udp', 19452), ('udp', 14542))
    sitl = Sitl('px4', HOME, instance=4)
    assert (sitl.url, sitl.profile, sitl.system_id) == ('udpin:127.0.0.1:14544', 'px4', 5)
    auto = Sitl('ardupilot', HOME)
    assert auto.profile == 'ardupilot' and auto.instance is None and auto.log_path is None
    with pytest.raises(SitlError, match='picked at start'):
        auto.url
    assert auto.stop() is None                  # never started: nothing to stop


def test_command_lines(tmp_path):
    ap = fake_install(tmp_path, 'ardupilot', 'exit 0')
    argv, env = sitl_command(ap, HomePosition(60.1699, 24.9384, 30.25), 10.0, 3, 90.5,
                             tmp_path)
    assert argv == [str(ap.executable), '--model', '+', '--speedup', '10', '--defaults',
                    str(ap.data), '-I3', '-w', '--home', '60.1699,24.9384,30.25,90.5']
    assert env == {}
    px4 = fake_install(tmp_path, 'px4', 'exit 0')
    argv, env = sitl_command(px4, HomePosition(-33.5, 151.25, 2.0), 2.5, 5, 0.0, tmp_path)
    assert argv == [str(px4.executable), str(px4.data), '-d', '-i', '5', '-w', str(tmp_path)]
    assert env == {'PX4_SIM_MODEL': 'sihsim_quadx', 'PX4_SYS_AUTOSTART': '10040',
                   'PX4_SIM_SPEED_FACTOR': '2.5', 'PX4_HOME_LAT': '-33.5',
                   'PX4_HOME_LON': '151.25', 'PX4_HOME_ALT': '2'}


# -- where the SITL comes from -----------------------------------------------------------

def test_ardupilot_env_var_wins_over_the_shared_folder(no_sitl, tmp_path):
    shared = fake_shared(no_sitl, tmp_path / 'shared' / 'sitl')
    script(shared / 'bin' / 'arducopter', 'exit 0')
    (shared / 'copter.parm').write_text('')
    found = find_sitl('ardupilot')
    assert (found.executable, found.data, found.source) == (
        shared / 'bin' / 'arducopter', shared / 'copter.parm', str(shared))
    mine = script(tmp_path / 'mine' / 'bin' / 'arducopter', 'exit 0')
    (tmp_path / 'mine' / 'copter.parm').write_text('')     # one folder up from the binary
    no_sitl.setenv('ARDUPILOT_SITL_BIN', str(mine))
    found = find_sitl('ardupilot')
    assert (found.executable, found.data, found.source) == (
        mine, tmp_path / 'mine' / 'copter.parm', '$ARDUPILOT_SITL_BIN')
    parm = tmp_path / 'my.parm'
    parm.write_text('')
    no_sitl.setenv('ARDUPILOT_SITL_DEFAULTS', str(parm))
    assert find_sitl('ardupilot').data == parm
    assert sitl_missing_reason('ardupilot') == ''


def test_px4_env_var_wins_over_the_shared_tarball(no_sitl, tmp_path):
    shared = fake_shared(no_sitl, tmp_path / 'shared' / 'sitl')
    (shared / 'px4-sitl-bin.tar.xz').write_bytes(b'not read')
    folder = fake_px4_dir(tmp_path / 'px4-sitl')
    no_sitl.setenv('PX4_SITL_DIR', str(folder))
    found = find_sitl('px4')
    assert (found.executable, found.data, found.source) == (
        folder / 'bin' / 'px4', folder / 'etc', '$PX4_SITL_DIR')
    assert not (tmp_path / 'cache').exists()    # the tarball was not unpacked


@pytest.mark.parametrize('autopilot, var, match', [
    ('ardupilot', 'ARDUPILOT_SITL_BIN', r'\$ARDUPILOT_SITL_BIN=.*nope is not an executable'),
    ('px4', 'PX4_SITL_DIR', r'\$PX4_SITL_DIR=.*nope: .*nope is not a folder'),
    ('ardupilot', 'ARDUPILOT_DIR', r'\$ARDUPILOT_DIR=.*nope is not a checkout \(no waf'),
    ('px4', 'PX4_DIR', r'\$PX4_DIR=.*nope is not a checkout \(no Makefile'),
])
def test_a_variable_naming_nothing_is_a_clear_error(no_sitl, tmp_path, autopilot, var, match):
    shared = fake_shared(no_sitl, tmp_path / 'shared' / 'sitl')
    script(shared / 'bin' / 'arducopter', 'exit 0')
    (shared / 'copter.parm').write_text('')
    no_sitl.setenv(var, str(tmp_path / 'nope'))
    if var in ('ARDUPILOT_DIR', 'PX4_DIR'):    # a checkout is looked at when nothing else is
        no_sitl.setattr(sitl_module, 'shared_sitl_dir', lambda starts=None: None)
    with pytest.raises(SitlNotFoundError, match=match) as err:
        find_sitl(autopilot)
    assert isinstance(err.value, InvalidInputError)
    assert 'to get one, set $' in str(err.value)


def test_a_px4_folder_without_px4_is_named(no_sitl, tmp_path):
    (tmp_path / 'px4-sitl' / 'etc').mkdir(parents=True)
    no_sitl.setenv('PX4_SITL_DIR', str(tmp_path / 'px4-sitl'))
    with pytest.raises(SitlNotFoundError, match='has no executable bin/px4'):
        find_sitl('px4')


@pytest.mark.parametrize('autopilot, names', [
    ('ardupilot', ('$ARDUPILOT_SITL_BIN', '$ARDUPILOT_SITL_DEFAULTS', '$ARDUPILOT_DIR',
                   '../shared/sitl', 'bin/arducopter', '--build', './waf copter')),
    ('px4', ('$PX4_SITL_DIR', '$PX4_DIR', '../shared/sitl', 'px4-sitl-bin.tar.xz', '--build',
             'make px4_sitl_default')),
])
def test_not_found_says_how_to_get_one(no_sitl, autopilot, names):
    with pytest.raises(SitlNotFoundError) as err:
        find_sitl(autopilot)
    message = str(err.value)
    assert message.startswith(f'no {autopilot} SITL: none found; to get one, ')
    for name in names:
        assert name in message
    assert sitl_missing_reason(autopilot) == message
    with pytest.raises(SitlNotFoundError):
        Sitl(autopilot, HOME).start()           # nothing started, nothing left
    assert main([autopilot, '--home', '60.17,24.94,30']) == 2


def test_the_shared_folder_is_found_up_the_parents(tmp_path):
    (tmp_path / 'shared' / 'sitl').mkdir(parents=True)
    (tmp_path / 'repo' / 'a' / 'b').mkdir(parents=True)
    assert shared_sitl_dir([tmp_path / 'repo' / 'a' / 'b']) == tmp_path / 'shared' / 'sitl'
    assert shared_sitl_dir([tmp_path / 'repo']) == tmp_path / 'shared' / 'sitl'


def make_px4_tarball(path: pathlib.Path, tmp_path: pathlib.Path) -> pathlib.Path:
    """Write a px4-sitl-bin.tar.xz of a fake px4-sitl (bin/px4, a link to it, etc/)."""
    folder = fake_px4_dir(tmp_path / 'src' / 'px4-sitl')
    (folder / 'bin' / 'px4-commander').symlink_to('px4')
    path.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(path, 'w:xz') as tar:
        tar.add(folder, arcname='px4-sitl')
    return path


def test_the_px4_tarball_is_unpacked_once_per_version(no_sitl, tmp_path):
    shared = fake_shared(no_sitl, tmp_path / 'shared' / 'sitl')
    tarball = make_px4_tarball(shared / 'px4-sitl-bin.tar.xz', tmp_path)
    found = find_sitl('px4')
    root = tmp_path / 'cache' / 'uav-planner'
    assert found.executable.parent.parent.parent == root
    assert found.executable.parent.parent.name.startswith('px4-sitl-')
    assert os.access(found.executable, os.X_OK) and (found.data / 'init.d-posix').is_dir()
    assert os.readlink(found.executable.parent / 'px4-commander') == 'px4'
    marker = found.executable.parent.parent / 'marker'
    marker.write_text('')
    assert find_sitl('px4') == found and marker.exists()   # not unpacked again
    assert [p.name for p in root.iterdir() if p.name.startswith('.')] == []
    os.utime(tarball, ns=(0, 1_000_000_000))                 # a new tarball: a new folder
    again = find_sitl('px4')
    assert again.executable != found.executable and again.executable.is_file()
    no_sitl.delenv('XDG_CACHE_HOME')
    no_sitl.setenv('HOME', str(tmp_path / 'home'))
    assert str(find_sitl('px4').executable).startswith(str(tmp_path / 'home' / '.cache'))


def test_a_broken_px4_tarball_is_named(no_sitl, tmp_path):
    shared = fake_shared(no_sitl, tmp_path / 'shared' / 'sitl')
    (shared / 'px4-sitl-bin.tar.xz').write_bytes(b'not a tarball')
    with pytest.raises(SitlNotFoundError, match='cannot unpack .*px4-sitl-bin.tar.xz'):
        find_sitl('px4')


def fake_ardupilot_checkout(folder: pathlib.Path, status: int = 0) -> pathlib.Path:
    """Make a checkout whose ./waf logs its arguments and builds a fake arducopter."""
    script(folder / 'waf', f'echo "$@" >> waf.calls\n[ "$1" = copter ] && mkdir -p build/sitl/'
           'bin && printf "#!/bin/sh\\n" > build/sitl/bin/arducopter && chmod +x build/sitl/'
           f'bin/arducopter\nexit {status}')
    parm = folder / 'Tools' / 'autotest' / 'default_params' / 'copter.parm'
    parm.parent.mkdir(parents=True)
    parm.write_text('')
    return folder


def test_an_ardupilot_checkout_is_built_only_when_asked(no_sitl, tmp_path):
    with pytest.raises(SitlNotFoundError, match=r'build=True needs \$ARDUPILOT_DIR'):
        find_sitl('ardupilot', build=True)
    checkout = fake_ardupilot_checkout(tmp_path / 'ardupilot')
    no_sitl.setenv('ARDUPILOT_DIR', str(checkout))
    with pytest.raises(SitlNotFoundError, match=r'has no build/sitl/bin/arducopter yet: pass '
                                                r'build=True \(--build\)'):
        find_sitl('ardupilot')
    assert not (checkout / 'waf.calls').exists()
    built = find_sitl('ardupilot', build=True)
    assert (checkout / 'waf.calls').read_text() == 'configure --board sitl\ncopter\n'
    assert built.executable == checkout / 'build' / 'sitl' / 'bin' / 'arducopter'
    assert built.data == checkout / 'Tools' / 'autotest' / 'default_params' / 'copter.parm'
    assert find_sitl('ardupilot') == built      # built once: found from then on
    failing = fake_ardupilot_checkout(tmp_path / 'failing', status=1)
    no_sitl.setenv('ARDUPILOT_DIR', str(failing))
    with pytest.raises(SitlError, match=r'./waf configure --board sitl failed \(status 1\)'):
        find_sitl('ardupilot', build=True)


def test_a_px4_checkout_is_built_with_make(no_sitl, tmp_path):
    if shutil.which('make') is None:
        pytest.skip('no make')
    checkout = tmp_path / 'PX4-Autopilot'
    checkout.mkdir()
    (checkout / 'Makefile').write_text(
        'px4_sitl_default:\n\tmkdir -p build/px4_sitl_default/bin '
        'build/px4_sitl_default/etc/init.d-posix\n'
        '\tprintf "#!/bin/sh\\n" > build/px4_sitl_default/bin/px4\n'
        '\tchmod +x build/px4_sitl_default/bin/px4\n'
        '\ttouch build/px4_sitl_default/etc/init.d-posix/rcS\n')
    no_sitl.setenv('PX4_DIR', str(checkout))
    with pytest.raises(SitlNotFoundError, match='has no build/px4_sitl_default yet'):
        find_sitl('px4')
    built = find_sitl('px4', build=True)
    assert built.executable == checkout / 'build' / 'px4_sitl_default' / 'bin' / 'px4'
    assert built.data == checkout / 'build' / 'px4_sitl_default' / 'etc'


# -- the home of a plan ------------------------------------------------------------------

def test_home_from_a_plan_file_is_its_station(tmp_path):
    plan = make_plan([Waypoint(30.0, -40.0, 2.5, 0.0), Waypoint(30.0, -40.0, 52.5, 5.0),
                      Waypoint(100.0, 0.0, 52.5, 13.0, ('u1',)),
                      Waypoint(30.0, -40.0, 2.5, 60.0)], station=(30.0, -40.0, 2.5))
    path = tmp_path / 'plan.json'
    plan.write_json(path)
    home = home_from_plan(Plan.read_json(path))
    assert home.alt_amsl_m == 502.5             # origin 500 m + station z 2.5 m
    # 40 m south and 30 m east of 47 N 8 E; the mission's home item agrees to its degE7.
    assert home.lat_deg == pytest.approx(47.0 - 40.0 / 111_150.0, abs=2e-6)
    assert home.lon_deg == pytest.approx(8.0 + 30.0 / 75_950.0, abs=2e-6)
    items_home = home_position(plan)
    assert home.lat_deg == pytest.approx(items_home.lat_deg, abs=1e-7)
    assert home.lon_deg == pytest.approx(items_home.lon_deg, abs=1e-7)
    tiny = home_from_plan(tiny_plan())          # its station is at the origin
    assert (tiny.lat_deg, tiny.lon_deg, tiny.alt_amsl_m) == (
        pytest.approx(47.0), pytest.approx(8.0), 502.5)


def test_cli_bad_input_exits_2(tmp_path, capsys):
    assert main(['ardupilot', '--home', '60.1,24.9']) == 2
    assert 'must be LAT,LON,ALT_AMSL' in capsys.readouterr().err
    assert main(['ardupilot', '--home', '95,24.9,3']) == 2
    assert 'home lat_deg must be a finite number in [-90, 90] deg' in capsys.readouterr().err
    assert main(['px4', '--home', '60,24,3', '--heading-deg', '10']) == 2
    assert main(['px4', '--plan', str(tmp_path / 'missing.json')]) == 2
    assert 'cannot read plan' in capsys.readouterr().err
    with pytest.raises(SystemExit) as err:
        main(['apm', '--home', '60,24,3'])
    assert err.value.code == 2


# -- instances and ports -----------------------------------------------------------------

def test_a_busy_port_makes_an_instance_busy(tmp_path):
    instance = free_instance('ardupilot', 60)    # far from the instances people use
    port = 5762 + 10 * instance
    with socket.socket() as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(('127.0.0.1', port))
        sock.listen()
        assert not port_free('tcp', port)
        assert instance_busy('ardupilot', instance) == f'TCP port {port} in use'
        assert free_instance('ardupilot', instance) > instance
        fake = fake_install(tmp_path, 'ardupilot', 'exec sleep 30')
        sitl = Sitl('ardupilot', HOME, instance=instance, install=fake)
        with pytest.raises(InvalidInputError, match=f'instance {instance} of ardupilot is busy '
                                                    rf'\(TCP port {port} in use\)'):
            sitl.start()
        assert sitl.pid is None and sitl.workdir is None
    assert port_free('tcp', port)


def test_a_px4_server_lock_makes_an_instance_busy():
    instance = free_instance('px4', 7)
    lock = f'/tmp/px4_lock-{instance}'
    existed = os.path.exists(lock)
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import fcntl, os, sys, time\n'
         'fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o666)\n'
         'fcntl.lockf(fd, fcntl.LOCK_EX)\nprint("locked", flush=True)\ntime.sleep(30)', lock],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == 'locked\n'
        assert instance_busy('px4', instance) == f'a PX4 server holds {lock}'
    finally:
        holder.kill()
        holder.wait(timeout=10)
        holder.stdout.close()
        if not existed:
            os.unlink(lock)
    assert instance_busy('px4', instance) == ''


# -- the process group, with fake SITLs ---------------------------------------------------

def test_a_sitl_that_exits_during_start_up_fails_fast_with_its_log(tmp_path):
    fake = fake_install(tmp_path, 'ardupilot', 'echo "no such frame" >&2\nexit 3')
    sitl = Sitl('ardupilot', HOME, workdir=tmp_path / 'run', install=fake)
    started = time.monotonic()
    with pytest.raises(SitlError, match=r'(?s)exited during start-up \(status 3\).*'
                                        'no such frame'):
        sitl.start()
    assert time.monotonic() - started < 5.0
    assert not sitl.running and group_gone(sitl.pid)
    assert sitl.log_path.is_file()              # a failed run keeps its folder
    sitl.stop()
    assert sitl.log_path.is_file()


def test_a_sitl_that_never_serves_is_stopped_at_the_timeout(tmp_path):
    fake = fake_install(tmp_path, 'ardupilot', 'sleep 30 &\nexec sleep 30')
    sitl = Sitl('ardupilot', HOME, workdir=tmp_path / 'run', install=fake,
                start_timeout_s=0.5)
    with pytest.raises(SitlError, match='did not serve MAVLink within 0.5 s'):
        sitl.start()
    assert group_gone(sitl.pid, 0.0)            # the child sleep too


def test_stop_kills_a_group_that_ignores_sigterm(tmp_path):
    fake = fake_install(tmp_path, 'ardupilot',
                        "trap '' TERM INT\necho 'SERIAL0 on TCP port 5760' >&2\n"
                        'sleep 30 &\nsleep 30 &\nwait')
    with Sitl('ardupilot', HOME, install=fake) as sitl:
        assert sitl.running and sitl.startup_s < 5.0
        workdir, pgid = sitl.workdir, sitl.pid
        assert os.getpgid(pgid) == pgid and os.getsid(pgid) == pgid
        log = sitl.log_path.read_text()
        assert log.startswith(f'# {fake.executable} --model + --speedup 10 --defaults ')
        started = time.monotonic()
        assert sitl.stop(timeout_s=0.5) == -signal.SIGKILL
        assert time.monotonic() - started < 5.0
        assert group_gone(pgid, 0.0)
        assert sitl.stop() == -signal.SIGKILL   # idempotent
    assert not workdir.exists()                 # a clean stop removes the temporary folder


def test_a_lost_race_for_an_instance_moves_to_the_next(tmp_path):
    calls = tmp_path / 'calls'
    fake = fake_install(tmp_path, 'ardupilot', f'echo "$7" >> {calls}\n'
                        f'if [ $(wc -l < {calls}) -eq 1 ]; then\n'
                        '  echo "bind failed on port 5760 - Address already in use" >&2\n'
                        '  exit 1\nfi\necho "SERIAL0 on TCP port" >&2\nexec sleep 30')
    keep = tmp_path / 'run'
    with Sitl('ardupilot', HOME, workdir=keep, install=fake) as sitl:
        first, second = calls.read_text().split()
        assert first != second and second == f'-I{sitl.instance}'
        assert sitl.url == sitl_url('ardupilot', sitl.instance)
    assert (keep / 'sitl.log').is_file()        # a folder given is kept
    calls.unlink()
    sitl = Sitl('ardupilot', HOME, instance=free_instance('ardupilot', 70), workdir=keep,
                install=fake)
    with pytest.raises(SitlError, match='could not take its ports'):
        sitl.start()


def test_px4_gets_its_environment_folder_and_instance(tmp_path):
    body = ('env | grep -E "^PX4_(HOME|SIM|SYS)" | sort > env.txt\npwd > cwd.txt\n'
            'echo "$@" > args.txt\n'
            'echo "INFO  [mavlink] mode: Onboard, data rate: 4000000 B/s on udp port '
            '$((14580 + $4)) remote port $((14540 + $4))"\n'
            'echo "INFO  [px4] Startup script returned successfully"\nsleep 0.3\n'
            'printf "INFO  [commander] \\033[32mReady for takeoff!\\033[0m\\n"\nexec sleep 30')
    fake = fake_install(tmp_path, 'px4', body)
    with Sitl('px4', HomePosition(47.5, 8.25, 410.0), speedup=4.0, install=fake,
              keep_workdir=True) as sitl:
        line = sitl.wait_log('Ready for takeoff', 5.0)
        assert line == 'INFO  [commander] Ready for takeoff!'
        with pytest.raises(TimeoutError, match="no log line matching 'never'"):
            sitl.wait_log('never', 0.2)
        workdir = sitl.workdir
        assert (workdir / 'cwd.txt').read_text().strip() == str(workdir)
        assert (workdir / 'args.txt').read_text().split() == [
            str(fake.data), '-d', '-i', str(sitl.instance), '-w', str(workdir)]
        assert (workdir / 'env.txt').read_text().splitlines() == [
            'PX4_HOME_ALT=410', 'PX4_HOME_LAT=47.5', 'PX4_HOME_LON=8.25',
            'PX4_SIM_MODEL=sihsim_quadx', 'PX4_SIM_SPEED_FACTOR=4', 'PX4_SYS_AUTOSTART=10040']
    assert (workdir / 'sitl.log').is_file()     # keep_workdir
    shutil.rmtree(workdir)
    no_link = fake_install(tmp_path, 'px4', 'echo "Startup script returned successfully"\n'
                           'exec sleep 30')
    with pytest.raises(SitlError, match='PX4 started no API link from UDP'):
        Sitl('px4', HOME, workdir=tmp_path / 'no-link', install=no_link).start()


def test_a_killed_caller_leaves_no_sitl_behind(tmp_path):
    fake = fake_install(tmp_path, 'ardupilot', "echo 'SERIAL0 on TCP port' >&2\n"
                        'exec sleep 60')
    code = ('import sys, time\n'
            'from uav_priority_planner.core.mission import HomePosition\n'
            'from uav_priority_planner.mavlink.sitl import Sitl, SitlInstall\n'
            f'install = SitlInstall("ardupilot", {str(fake.executable)!r}, {str(fake.data)!r},'
            ' "test")\n'
            'sitl = Sitl("ardupilot", HomePosition(60.0, 24.0, 5.0), install=install,\n'
            f'            workdir={str(tmp_path / "run")!r}).start()\n'
            'print(sitl.pid, flush=True)\ntime.sleep(60)\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (SOURCE, os.environ.get('PYTHONPATH', '')) if p))
    caller = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                              env=env)
    try:
        pgid = int(caller.stdout.readline())
        assert not group_gone(pgid, 0.0)
    finally:
        caller.kill()
        caller.wait(timeout=10)
        caller.stdout.close()
    assert group_gone(pgid, 5.0)


# -- real SITLs --------------------------------------------------------------------------

def mavutil2():
    """Return pymavlink's mavutil on the MAVLink 2 dialect (whoever imported it first)."""
    os.environ['MAVLINK20'] = '1'
    from pymavlink import mavutil
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != '2.0':
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def receive(url: str, system_id: int, types: set, timeout_s: float) -> dict:
    """Return the first message of each type in ``types`` from ``system_id`` at ``url``."""
    mavutil = mavutil2()
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    got = {}
    try:
        deadline = time.monotonic() + timeout_s
        while set(got) != types and time.monotonic() < deadline:
            msg = conn.recv_match(type=sorted(types - set(got)), blocking=True, timeout=0.5)
            if msg is not None and msg.get_srcSystem() == system_id:
                got[msg.get_type()] = msg
    finally:
        conn.close()
    return got


def assert_stopped(pgid: int, ports) -> None:
    """Assert that the SITL's process group is gone and its ports are free again."""
    with pytest.raises(ProcessLookupError):
        os.killpg(pgid, 0)
    assert [p for p in ports if not port_free(*p)] == []


ARDUPILOT_MISSING = sitl_missing_reason('ardupilot')
PX4_MISSING = sitl_missing_reason('px4')


@pytest.mark.skipif(bool(ARDUPILOT_MISSING), reason=ARDUPILOT_MISSING)
def test_ardupilot_sitl_heartbeat_on_its_url_then_a_clean_stop():
    started = time.monotonic()
    with Sitl('ardupilot', HOME, speedup=10.0) as sitl:
        pgid, ports, workdir = sitl.pid, sitl.ports, sitl.workdir
        assert sitl.url == f'tcp:127.0.0.1:{5760 + 10 * sitl.instance}'
        got = receive(sitl.url, 1, {'HEARTBEAT'}, 15.0)
        assert got['HEARTBEAT'].autopilot == mavutil2().mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert sitl.running
        assert (workdir / 'eeprom.bin').is_file()
    assert_stopped(pgid, ports)
    assert not workdir.exists()
    assert time.monotonic() - started < 30.0


@pytest.mark.skipif(bool(PX4_MISSING), reason=PX4_MISSING)
def test_px4_sitl_speaks_on_its_own_instance_link_then_a_clean_stop():
    started = time.monotonic()
    with Sitl('px4', HOME, speedup=10.0) as sitl:
        pgid, ports = sitl.pid, sitl.ports
        assert sitl.url == f'udpin:127.0.0.1:{14540 + sitl.instance}'
        assert sitl.system_id == sitl.instance + 1
        sitl.wait_log('Ready for takeoff', 20.0)
        wanted = {'HEARTBEAT', 'GLOBAL_POSITION_INT', 'MISSION_CURRENT', 'BATTERY_STATUS',
                  'EXTENDED_SYS_STATE', 'HOME_POSITION'}
        got = receive(sitl.url, sitl.system_id, wanted, 15.0)
        assert set(got) == wanted
        assert got['HEARTBEAT'].autopilot == mavutil2().mavlink.MAV_AUTOPILOT_PX4
        # SIH keeps its home in float32 parameters: within a metre of ours.
        assert got['HOME_POSITION'].latitude / 1e7 == pytest.approx(HOME.lat_deg, abs=1e-5)
        assert got['HOME_POSITION'].longitude / 1e7 == pytest.approx(HOME.lon_deg, abs=1e-5)
        assert (sitl.workdir / 'parameters.bson').is_file()
    assert_stopped(pgid, ports)
    assert time.monotonic() - started < 30.0


@pytest.mark.skipif(bool(ARDUPILOT_MISSING), reason=ARDUPILOT_MISSING)
def test_two_ardupilot_sitls_side_by_side():
    with Sitl('ardupilot', HOME) as one, Sitl('ardupilot', HOME) as two:
        assert one.instance != two.instance and one.url != two.url
        for sitl in (one, two):
            assert 'HEARTBEAT' in receive(sitl.url, 1, {'HEARTBEAT'}, 15.0)
        assert one.running and two.running
        stopped = [(one.pid, one.ports), (two.pid, two.ports)]
    for pgid, ports in stopped:
        assert_stopped(pgid, ports)
