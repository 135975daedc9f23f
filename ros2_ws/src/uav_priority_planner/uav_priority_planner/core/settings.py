"""
Validated, frozen parameter dataclasses: one schema for the YAML config, the CLI and ROS.

Every numeric field carries ``metadata`` with a description (``doc``, with its unit) and
its range (``min``, ``max``, ``min_open``). ``check_fields`` validates any such dataclass
with :mod:`.validate` (so a field's message names it, its range and its unit), and
``from_mapping`` builds one from nested dicts, rejecting unknown keys by name.
"""

import dataclasses
import re
import typing

from .errors import ConfigError
from .validate import boolean, choice, integer, real


def param(default, doc: str, lo=None, hi=None, lo_open: bool = False, choices=None):
    """
    Declare a dataclass field with its description and range.

    Parameters
    ----------
    default
        Default value (None means "derived", documented in ``doc``).
    doc
        Description, with the unit in brackets.
    lo, hi
        Inclusive bounds (``lo`` exclusive when ``lo_open``); None for no bound.
    lo_open
        Whether ``lo`` is excluded.
    choices
        Allowed values for a string field.

    The unit shown in a message is the first bracketed word of ``doc`` (``[m/s]``; ``[-]``
    shows none).

    """
    return dataclasses.field(default=default, metadata={
        'doc': doc, 'min': lo, 'max': hi, 'min_open': lo_open, 'choices': choices})


def _base_type(tp):
    """Return (type, optional) for a field annotation."""
    if typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0], True
    return tp, False


def _unit(doc: str) -> str:
    """Return the unit of a field's description: its first bracketed word ('' for [-])."""
    match = re.search(r'\[([^\]]+)\]', doc)
    return '' if match is None or match.group(1) == '-' else match.group(1)


def check_fields(obj) -> None:
    """
    Coerce and validate every field of a dataclass built with :func:`param`.

    Booleans, integers and floats are checked by :mod:`.validate` (a bool is no number;
    numpy scalars are accepted and stored as Python values), strings here.

    Raises
    ------
    ConfigError
        Naming the field, its value and the allowed range (with its unit).

    """
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        tp, optional = _base_type(hints[f.name])
        meta = f.metadata
        if dataclasses.is_dataclass(tp):
            continue
        if value is None:
            if optional:
                continue
            raise ConfigError(f'{type(obj).__name__}.{f.name} must be set')
        lo, hi = meta.get('min'), meta.get('max')
        if tp is bool:
            value = boolean(value, f.name, ConfigError)
        elif tp is str:
            if not isinstance(value, str):
                raise ConfigError(f'{f.name} must be a string, got {value!r}')
            if meta.get('choices'):
                choice(value, f.name, meta['choices'], ConfigError)
        elif tp is int:
            if lo is not None and meta.get('min_open'):
                lo += 1
            value = integer(value, f.name, lo=lo, hi=hi, error=ConfigError)
        elif tp is float:
            value = real(value, f.name, lo=lo, hi=hi, lo_open=bool(meta.get('min_open')),
                         unit=_unit(meta.get('doc', '')), error=ConfigError)
        object.__setattr__(obj, f.name, value)


def from_mapping(cls, data, where: str = ''):
    """
    Build dataclass ``cls`` from a (nested) mapping, rejecting unknown keys.

    Parameters
    ----------
    cls
        A dataclass whose fields are plain values or nested dataclasses.
    data
        Mapping of field name to value (missing fields keep their defaults).
    where
        Dotted prefix for error messages.

    Raises
    ------
    ConfigError
        On an unknown key, a value of the wrong type or out of range.

    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f'{where or "config"} must be a mapping, got {type(data).__name__}')
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f'unknown config key {where + unknown[0]!r}'
                          f' (known: {", ".join(sorted(names))})')
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        tp, _ = _base_type(hints[f.name])
        if dataclasses.is_dataclass(tp):
            kwargs[f.name] = from_mapping(tp, data[f.name], f'{where}{f.name}.')
        else:
            kwargs[f.name] = data[f.name]
    try:
        return cls(**kwargs)
    except ConfigError as err:
        raise ConfigError(f'{where}{err}') from err


def to_mapping(obj) -> dict:
    """Return a dataclass as nested plain dicts."""
    return dataclasses.asdict(obj)


def flatten(obj, prefix: str = '') -> dict:
    """
    Return {dotted.name: (value, field)} for every leaf field of a nested dataclass.

    Used for ROS parameters (``uav.speed_mps``) and CLI overrides.
    """
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, f'{prefix}{f.name}.'))
        else:
            out[prefix + f.name] = (value, f)
    return out


def unflatten(flat: dict) -> dict:
    """Turn {dotted.name: value} into nested dicts (the inverse of :func:`flatten`'s keys)."""
    nested: dict = {}
    for key, value in flat.items():
        parts = key.split('.')
        node = nested
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return nested
