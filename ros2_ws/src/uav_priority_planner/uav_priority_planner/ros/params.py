"""
Declare config sections as ROS parameters and read them back into the core Config.

Parameter names are the config's dotted keys (``uav.speed_mps``). A config value that is
null (derived) is a NaN double parameter. Descriptions and ranges come from the core
dataclasses' metadata, so the YAML file, the CLI and ROS share one schema.
"""

import math
import typing

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.config import Config
from ..core.errors import ConfigError
from ..core.settings import flatten, from_mapping, unflatten
from ..core.validate import is_integer


def declare_config(node: Node, config: Config, sections: typing.Sequence[str],
                   read_only: bool = False) -> list:
    """
    Declare every field of the given config sections as a parameter of ``node``.

    Parameters
    ----------
    node
        The node.
    config
        Values to declare (defaults, possibly overridden by a YAML file).
    sections
        Top-level config sections, e.g. ['uav', 'planner'].
    read_only
        Declare them read only (values used once, at start).

    Returns
    -------
    list
        The declared parameter names.

    """
    names = []
    for key, (value, f) in flatten(config).items():
        if key.split('.')[0] not in sections:
            continue
        meta = f.metadata
        desc = ParameterDescriptor(description=meta.get('doc', ''), read_only=read_only)
        ros_value = math.nan if value is None else value
        if isinstance(ros_value, float):
            lo, hi = meta.get('min'), meta.get('max')
            if (lo is not None or hi is not None) and value is not None:
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(lo) if lo is not None else -1e300,
                    to_value=float(hi) if hi is not None else 1e300, step=0.0)]
        elif is_integer(ros_value):
            lo, hi = meta.get('min'), meta.get('max')
            if lo is not None and hi is not None and hi < 2**62:
                desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        node.declare_parameter(key, ros_value, desc)
        names.append(key)
    return names


def config_from_node(node: Node, names: typing.Sequence[str], base: Config,
                     changes: typing.Optional[dict] = None) -> Config:
    """
    Build a Config from the node's parameters ``names`` over ``base``.

    Parameters
    ----------
    node
        The node.
    names
        Parameter names (dotted config keys).
    base
        Config providing every other section.
    changes
        {name: value} to apply on top of the current values (a pending set request).

    Raises
    ------
    ConfigError
        If a value is invalid (the message names it).

    """
    flat = {k: v for k, (v, _) in flatten(base).items()}
    for name in names:
        value = node.get_parameter(name).value
        if changes and name in changes:
            value = changes[name]
        if isinstance(value, float) and math.isnan(value):
            value = None
        flat[name] = value
    return from_mapping(Config, unflatten(flat))


def validate_on_set(node: Node, names: typing.Sequence[str], base_getter) -> None:
    """
    Reject parameter changes that would make the config invalid, with the reason.

    Parameters
    ----------
    node
        The node.
    names
        Its config parameter names.
    base_getter
        Callable returning the node's current Config.

    """
    def callback(params: typing.List[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in names}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            config_from_node(node, names, base_getter(), changes)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
