"""
Workers for the coarse parallel work: in-process, or Ray tasks on this machine or a cluster.

``Workers.of(spec)`` reads ``planner.workers``:

- ``0`` (the default): everything in-process, ``map`` is a plain loop and Ray is not imported;
- ``'local'`` / ``'local:N'``: a private Ray instance on this machine with all its CPUs or N,
  bound to the loopback interface only (127.0.0.1), dashboard and usage statistics off;
- ``'auto'``: the Ray cluster this machine has joined (``ray start`` run here);
- ``'ray://host:port'``: an existing cluster through Ray Client (needs ``ray[client]``,
  i.e. grpcio, which the project's lock does not pin).

``map(fn, items, *shared)`` returns ``[fn(item, *shared) for item in items]`` in item order,
whatever runs it. On Ray the items go to tasks in contiguous batches (:func:`split`) big enough
that each task works for at least :data:`TASK_SECONDS` (a task costs Ray about a millisecond
or more), and ``fn`` and the shared arguments are stored once (``ray.put``) instead of being
pickled into every task, and deserialized once per worker process (the items of one map see
the same objects, as in-process). An exception raised by ``fn`` in a task is raised again in
the caller with its own type and message (the task's traceback chained to it).

The core is handed a ``Workers`` (or anything with the same ``map``) and never imports this
module or Ray. Results are the same as in-process, bit for bit, as long as ``fn`` is
deterministic for its arguments (seeded random generators, no global state).
"""

import collections
import math
import os
import sys
import time
from typing import Any, Callable, List, Optional, Sequence

from .core.config import parse_workers

#: Each Ray task should do at least this much work [s] (Ray's per-task cost is milliseconds).
TASK_SECONDS = 0.1


def ray_workers(spec: Any) -> Optional['Workers']:
    """
    Return the Ray workers ``planner.workers`` names, or None for in-process (0).

    None lets the callers keep their in-process path (per-item progress); Ray is then not
    imported.
    """
    if parse_workers(spec)[0] == 'inline':
        return None
    return Workers.of(spec)


def split(items: Sequence, size: Optional[int] = None, count: Optional[int] = None) -> List[list]:
    """
    Split items into contiguous batches, in order.

    Parameters
    ----------
    items
        The items.
    size
        Items per batch (the last one may be smaller), >= 1.
    count
        Number of batches instead, >= 1: sizes differ by at most one, larger first; never
        more batches than items. Give exactly one of ``size`` and ``count``.

    Returns
    -------
    list of list
        The batches; concatenated they are ``list(items)`` (none for no items).

    Raises
    ------
    ValueError
        When neither or both of ``size`` and ``count`` are given, or one is < 1.

    """
    items = list(items)
    if (size is None) == (count is None):
        raise ValueError('split: give exactly one of size and count')
    if size is not None:
        if int(size) < 1:
            raise ValueError(f'split: size {size} < 1')
        size = int(size)
        return [items[i:i + size] for i in range(0, len(items), size)]
    if int(count) < 1:
        raise ValueError(f'split: count {count} < 1')
    count = min(int(count), len(items))
    if count == 0:
        return []
    base, extra = divmod(len(items), count)
    batches, start = [], 0
    for i in range(count):
        stop = start + base + (1 if i < extra else 0)
        batches.append(items[start:stop])
        start = stop
    return batches


def batch_size_for(item_seconds: float, task_seconds: float = TASK_SECONDS) -> int:
    """
    Return how many items one task needs to work for at least ``task_seconds``.

    Parameters
    ----------
    item_seconds
        Time of one item [s] (measured; 0 or less counts as very fast).
    task_seconds
        Work per task wanted [s].

    Returns
    -------
    int
        ceil(task_seconds / item_seconds), at least 1, at most 1,000,000.

    """
    if not item_seconds > 0.0:
        return 1_000_000
    return int(min(max(math.ceil(task_seconds / item_seconds), 1), 1_000_000))


#: In a Ray worker process: the function and shared arguments of the latest maps, by object
#: id, so that each is deserialized once per worker (not once per task) and every item of a
#: map sees the same objects, as in-process (caches keyed on them keep working).
_SHARED = collections.OrderedDict()
#: How many objects ``_SHARED`` keeps.
_SHARED_KEEP = 8


def _resolve(refs: list) -> list:
    """Return the values of Ray object refs, through this worker's cache."""
    import ray
    values = []
    for ref in refs:
        key = ref.hex()
        if key in _SHARED:
            _SHARED.move_to_end(key)
        else:
            _SHARED[key] = ray.get(ref)
            while len(_SHARED) > _SHARED_KEEP:
                _SHARED.popitem(last=False)
        values.append(_SHARED[key])
    return values


def _run_batch(refs: list, batch: list) -> list:
    """Apply the function to each item of one batch (the body of a Ray task)."""
    fn, *shared = _resolve(refs)
    return [fn(item, *shared) for item in batch]


def _extra_sys_path() -> List[str]:
    """Return this process's sys.path entries that the interpreter does not add by itself."""
    own = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix)}
    extra = []
    for entry in sys.path:
        if not entry or not os.path.exists(entry):
            continue
        real = os.path.realpath(entry)
        if any(real == p or real.startswith(p + os.sep) for p in own) or entry in extra:
            continue
        extra.append(entry)
    return extra


def _package_root() -> str:
    """Return the folder that holds the ``uav_priority_planner`` package in use."""
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Workers:
    """
    Where ``map`` runs: in this process or on Ray. Build one with :meth:`of`.

    A context manager: leaving it (or :meth:`close`) shuts Ray down only if this object
    started it (``'local'``) or connected to it (``'auto'``, ``ray://``); a Ray already
    initialized by the caller is used as it is and left running.
    """

    def __init__(self, kind: str, ray_module=None, owned: bool = False, cpus: int = 0,
                 spec: Any = 0):
        """
        Wrap a running Ray (or none); use :meth:`of` rather than this.

        Parameters
        ----------
        kind
            'inline', 'local', 'auto' or 'client' (see :func:`parse_workers`).
        ray_module
            The imported ``ray`` module, None for in-process.
        owned
            Whether :meth:`close` calls ``ray.shutdown()``.
        cpus
            The number of workers (0 in-process).
        spec
            The spec this was made from (for ``repr``).

        """
        self._kind = kind
        self._ray = ray_module
        self._owned = owned
        self._cpus = int(cpus)
        self._spec = spec
        self._task = None if ray_module is None else ray_module.remote(_run_batch)

    @classmethod
    def of(cls, spec: Any = 0, runtime_env: Optional[dict] = None,
           init_options: Optional[dict] = None) -> 'Workers':
        """
        Return the workers a spec names, starting or joining Ray if it names Ray.

        Parameters
        ----------
        spec
            ``planner.workers``: 0, 'local', 'local:N', 'auto' or 'ray://host:port' (see
            :func:`parse_workers`); a Workers is returned as it is.
        runtime_env
            Ray runtime environment for the tasks. Default: 'local' gives the workers this
            process's sys.path (so they import this very copy of the package, e.g. the source
            tree) and ``NUMBA_NUM_THREADS=1`` (one CPU per task); 'auto' and ray:// upload this
            package (``py_modules``), whose dependencies the cluster must have installed.
        init_options
            More keyword arguments for ``ray.init`` (e.g. ``object_store_memory``).

        Returns
        -------
        Workers
            Ready to ``map``.

        Raises
        ------
        ConfigError
            On a bad spec.
        RuntimeError
            When Ray is not installed (or ray:// without Ray Client), or a local Ray did not
            bind to the loopback interface.

        """
        if isinstance(spec, Workers):
            return spec
        kind, cpus, address = parse_workers(spec)
        if kind == 'inline':
            return cls('inline', spec=spec)
        if kind == 'client':
            try:
                import grpc  # noqa: F401  (Ray Client's transport)
            except ImportError as err:
                raise RuntimeError(
                    f'planner.workers {spec!r}: ray:// needs Ray Client, which needs grpcio '
                    f'(pip install "ray[client]=={_ray_version()}"); or run the planner on a '
                    "node of the cluster with planner.workers: 'auto'") from err
        ray = _import_ray(spec)
        if ray.is_initialized():
            return cls(kind, ray, owned=False, cpus=_cluster_cpus(ray), spec=spec)
        options = {'include_dashboard': False, 'logging_level': 'warning'}
        options.update(init_options or {})
        if kind == 'local':
            env = runtime_env if runtime_env is not None else _local_runtime_env()
            _init_loopback(ray, cpus, env, options)
        else:
            env = runtime_env if runtime_env is not None else {'py_modules': [
                os.path.join(_package_root(), 'uav_priority_planner')]}
            ray.init(address=address, runtime_env=env, **options)
        return cls(kind, ray, owned=True, cpus=_cluster_cpus(ray), spec=spec)

    @property
    def workers(self) -> int:
        """Return the number of workers: Ray's CPU count, 0 in-process."""
        return self._cpus

    @property
    def uses_ray(self) -> bool:
        """Return whether ``map`` runs Ray tasks."""
        return self._ray is not None

    def map(self, fn: Callable, items: Sequence, *shared,  # noqa: A003  (the executor's map)
            batch_size: Optional[int] = None, batches: Optional[int] = None) -> list:
        """
        Return ``[fn(item, *shared) for item in items]``, in item order.

        Parameters
        ----------
        fn
            A function of an item and the shared arguments; on Ray it must pickle
            (cloudpickle: a module-level function, a lambda, a numba dispatcher).
        items
            The items (each pickled into its batch's task).
        *shared
            Arguments common to every call (a map, a config): on Ray stored once and
            read once per worker. ``fn`` should not change them: in-process a change reaches
            every later item, on Ray only the later items of the same worker.
        batch_size, batches
            How to batch the items on Ray (ignored in-process): items per task, or the
            number of tasks (see :func:`split`). Neither: the first item runs here and is
            timed, and the rest go in batches of ``batch_size_for(that time)`` items.

        Returns
        -------
        list
            One result per item.

        Raises
        ------
        Exception
            What ``fn`` raised, with its type and message, the task's traceback chained to it
            when it ran on Ray (or Ray's own error if that exception could not be rebuilt).

        """
        items = list(items)
        if self._ray is None or not items:
            return [fn(item, *shared) for item in items]
        head = []
        if batch_size is None and batches is None:
            start = time.perf_counter()
            head = [fn(items[0], *shared)]
            batch_size = batch_size_for(time.perf_counter() - start)
            items = items[1:]
            if not items:
                return head
        ray = self._ray
        # Inside a list the refs reach the task unresolved: _resolve reads them once per worker.
        shared_refs = [ray.put(value) for value in (fn, *shared)]
        refs = [self._task.remote(shared_refs, batch)
                for batch in split(items, size=batch_size, count=batches)]
        try:
            parts = ray.get(refs)
        except ray.exceptions.RayTaskError as err:
            for ref in refs:
                ray.cancel(ref, force=False)
            cause = getattr(err, 'cause', None)
            if isinstance(cause, BaseException) and not isinstance(
                    cause, ray.exceptions.RayError):
                raise cause from err
            raise
        return head + [result for part in parts for result in part]

    def close(self) -> None:
        """Shut Ray down if this object started or joined it; idempotent."""
        if self._ray is not None and self._owned and self._ray.is_initialized():
            self._ray.shutdown()
        self._owned = False

    def __enter__(self) -> 'Workers':
        """Return self."""
        return self

    def __exit__(self, *exc) -> None:
        """Close (see :meth:`close`)."""
        self.close()

    def __repr__(self) -> str:
        """Return e.g. ``Workers('local:2', workers=2)``."""
        return f'Workers({self._spec!r}, workers={self._cpus})'


def _ray_version() -> str:
    """Return the installed Ray's version without importing it, or 'VERSION'."""
    try:
        from importlib.metadata import version
        return version('ray')
    except Exception:  # any failure: the version is only a hint in a message
        return 'VERSION'


def _import_ray(spec: Any):
    """Import Ray (usage statistics off), or explain that it is missing."""
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    try:
        import ray
    except ImportError as err:
        raise RuntimeError(
            f'planner.workers {spec!r} needs Ray, which is not installed (it is in '
            'requirements.lock); planner.workers: 0 runs everything in-process') from err
    return ray


def _cluster_cpus(ray) -> int:
    """Return the CPUs of the Ray cluster this process is connected to."""
    return int(ray.cluster_resources().get('CPU', 0))


def _local_runtime_env() -> dict:
    """Return the runtime env of a local Ray: this sys.path, one numba thread per task."""
    paths = _extra_sys_path()
    root = _package_root()
    if root not in paths:
        paths.insert(0, root)
    env_vars = {'PYTHONPATH': os.pathsep.join(paths)}
    env_vars['NUMBA_NUM_THREADS'] = os.environ.get('UAV_WORKER_NUMBA_THREADS', '1')
    return {'env_vars': env_vars}


def _init_loopback(ray, cpus: Optional[int], runtime_env: dict, options: dict) -> None:
    """
    Start a private Ray on this machine whose servers listen on 127.0.0.1 only.

    Ray binds its gRPC servers to every interface unless the node's address is the loopback
    one, and on Linux it replaces a loopback ``_node_ip_address`` by the machine's address
    unless RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER is 0; that variable (and the constant Ray read
    from it at import) is set for the start-up, and RAY_ADDRESS is ignored (address='local').

    """
    from ray._private import ray_constants
    saved_env = os.environ.get('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER')
    saved_flag = ray_constants.ENABLE_RAY_CLUSTER
    os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        context = ray.init(address='local', num_cpus=cpus, _node_ip_address='127.0.0.1',
                           runtime_env=runtime_env, **options)
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER', None)
        else:
            os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = saved_env
    node_ip = context.address_info.get('node_ip_address')
    if node_ip != '127.0.0.1':
        ray.shutdown()
        raise RuntimeError(f'a local Ray came up on {node_ip}, not on 127.0.0.1; not used')
