"""
OSM-style building tags -> heights, shared by every map importer.

A building is a feature tagged ``building`` or (unless BuildingsConfig.building_parts is off)
``building:part``, with any value but ``no``. The keys are OpenStreetMap's: ``height`` and
``min_height`` (lengths, metres unless a unit says otherwise), ``building:levels`` and
``building:min_level`` (storey counts). A building's top is its ``height``, else
``building:levels`` x the storey height, else its base + the default height; its base is
``min_height``, else ``building:min_level`` x the storey height, else 0. A value that does
not parse falls back to the next rule. Formats with 3D geometry (CityJSON, meshes) give the
heights directly (``SourceFeature.heights``).
"""

from dataclasses import dataclass
import logging
import math
import re
from typing import Mapping, Optional

import shapely

from ..config import BuildingsConfig
from ..obstacles import valid_heights
from ..validate import is_real

LOGGER = logging.getLogger('uav_priority_planner.maps')

#: Feet -> metres.
FOOT_M = 0.3048

#: The tags an importer needs to keep.
BUILDING_KEYS = ('building', 'building:part', 'height', 'min_height', 'building:levels',
                 'building:min_level')

_NUM = r'[+-]?(?:\d+(?:\.\d*)?|\.\d+)'
_METRES = re.compile(rf'^\s*({_NUM})\s*(?:m|metres?|meters?)?\s*$', re.IGNORECASE)
_FEET = re.compile(
    rf'^\s*({_NUM})\s*(?:\'|ft|feet|foot)\s*(?:({_NUM})\s*(?:"|in|inch|inches)?)?\s*$',
    re.IGNORECASE)
_PLAIN = re.compile(rf'^\s*({_NUM})\s*$')


@dataclass(frozen=True)
class SourceFeature:
    """
    One building as read from a map file, before projection.

    Parameters
    ----------
    feature_id
        Id of the source feature, e.g. ``way/123`` or ``relation/45``.
    geometry
        Footprint in geographic coordinates (x = lon, y = lat) [deg]: Polygon or MultiPolygon.
    tags
        The feature's tags (at least the :data:`BUILDING_KEYS` it has).
    split_parts
        Whether every polygon part gets a ``#i`` id suffix even when there is one.
    heights
        Base and top known from the geometry (3D formats); None: found from ``tags``.

    """

    feature_id: str
    geometry: shapely.Geometry
    tags: Mapping
    split_parts: bool = False
    heights: Optional['Heights'] = None


@dataclass(frozen=True)
class Heights:
    """
    Base and top of a building and where the top came from.

    Parameters
    ----------
    base_m, top_m
        Bottom and top heights above the ground [m].
    source
        ``height`` (the tag), ``levels`` (``building:levels``), ``default`` or ``geometry``
        (a 3D model's vertices).

    """

    base_m: float
    top_m: float
    source: str

    @property
    def is_valid(self) -> bool:
        """Whether 0 <= base < top <= MAX_OBSTACLE_HEIGHT_M, all finite (valid_heights)."""
        return bool(valid_heights(self.base_m, self.top_m))


def parse_length_m(value) -> Optional[float]:
    """
    Parse an OSM length such as ``height``.

    Accepted: a number (metres), ``"25"``, ``"25 m"``, ``"25.5m"``, ``"82'"``, ``"82 ft"``,
    ``12'6"`` (feet and inches). The sign is kept, so the caller can reject negatives.

    Parameters
    ----------
    value
        Tag value: a string or a number.

    Returns
    -------
    float or None
        The length [m], or None if the value does not parse.

    """
    if is_real(value):
        return float(value)
    if not isinstance(value, str):
        return None
    match = _METRES.match(value)
    if match:
        return float(match.group(1))
    match = _FEET.match(value)
    if match:
        feet = float(match.group(1))
        inches = float(match.group(2)) if match.group(2) else 0.0
        return (feet + math.copysign(inches, feet) / 12.0) * FOOT_M
    return None


def parse_number(value) -> Optional[float]:
    """
    Parse a plain number such as ``building:levels`` (``"5"``, ``"5.5"`` or 5).

    Parameters
    ----------
    value
        Tag value: a string or a number.

    Returns
    -------
    float or None
        The number, or None if the value does not parse.

    """
    if is_real(value):
        return float(value)
    if isinstance(value, str):
        match = _PLAIN.match(value)
        if match:
            return float(match.group(1))
    return None


def is_building(tags: Mapping, parts: bool = True) -> bool:
    """
    Return whether ``building`` (or, with ``parts``, ``building:part``) is set, but not to no.

    Parameters
    ----------
    tags
        The feature's tags.
    parts
        Whether a ``building:part`` counts.

    Returns
    -------
    bool
        Whether the feature is a building (or a building part).

    """
    for key in ('building', 'building:part') if parts else ('building',):
        value = tags.get(key)
        if value is not None and value != 'no':
            return True
    return False


def building_heights(tags: Mapping, options: BuildingsConfig, feature_id: str = '') -> Heights:
    """
    Find a building's base and top from its tags.

    The top is ``height``, else ``building:levels`` x ``options.level_height_m``, else
    base + ``options.default_height_m`` (a building of unknown height is given the default
    height above its base, so a part tagged only ``min_height`` keeps a positive height).
    The base is ``min_height``, else ``building:min_level`` x ``options.level_height_m``,
    else 0. The result is not validated: check :attr:`Heights.is_valid`.

    Parameters
    ----------
    tags
        The feature's tags.
    options
        Storey and default heights.
    feature_id
        Used in log messages only.

    Returns
    -------
    Heights
        Base, top [m] and the source of the top.

    """
    base = _length_tag(tags, 'min_height', feature_id)
    if base is None:
        levels = _number_tag(tags, 'building:min_level', feature_id)
        base = levels * options.level_height_m if levels is not None else 0.0
    top = _length_tag(tags, 'height', feature_id)
    if top is not None:
        return Heights(base, top, 'height')
    levels = _number_tag(tags, 'building:levels', feature_id)
    if levels is not None:
        return Heights(base, levels * options.level_height_m, 'levels')
    return Heights(base, base + options.default_height_m, 'default')


def _length_tag(tags: Mapping, key: str, feature_id: str) -> Optional[float]:
    value = tags.get(key)
    if value is None:
        return None
    parsed = parse_length_m(value)
    if parsed is None:
        LOGGER.debug('%s: %s=%r does not parse, ignored', feature_id, key, value)
    return parsed


def _number_tag(tags: Mapping, key: str, feature_id: str) -> Optional[float]:
    value = tags.get(key)
    if value is None:
        return None
    parsed = parse_number(value)
    if parsed is None:
        LOGGER.debug('%s: %s=%r does not parse, ignored', feature_id, key, value)
    return parsed
