"""A ground user: id, position in the map frame, priority, service time."""

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError
from .validate import real

#: How each numeric field is checked: (field, name in messages, keyword arguments of real).
_FIELDS = (('x_m', 'x_m', {'unit': 'm'}), ('y_m', 'y_m', {'unit': 'm'}),
           ('z_m', 'z_m', {'unit': 'm'}),
           ('w', 'priority w', {'lo': 0.0, 'hi': 1.0, 'lo_open': True}),
           ('dwell_s', 'dwell_s', {'lo': 0.0, 'unit': 's'}))


@dataclass(frozen=True)
class GroundUser:
    """
    A user: id, position in the map frame (ENU) [m], priority w in (0, 1], service time.

    ``dwell_s`` is how long the UAV hovers at the user's service point once it starts
    serving it [s], >= 0; 0 (the default, as in the paper) is an instantaneous service, and
    only such users can be served on the way (a user with a dwell time is served at a stop).

    This is where every user is checked, whatever made it (a users file, the registry, a ROS
    message): a reader converts its text and relies on this check, adding where the user
    came from to the message.

    Raises
    ------
    InvalidInputError
        On an empty id, a position that is not a finite number, w outside (0, 1], or a dwell
        time that is negative or not finite (:func:`.validate.real`: a bool or a text is not
        a number), e.g. ``user u1: priority w must be a finite number in (0, 1], got 1.5``.

    """

    user_id: str
    x_m: float
    y_m: float
    z_m: float
    w: float
    dwell_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.user_id, str) or not self.user_id.strip():
            raise InvalidInputError('user id must be a non-empty string')
        for field, name, bounds in _FIELDS:
            object.__setattr__(self, field, real(getattr(self, field),
                                                 f'user {self.user_id}: {name}', **bounds))

    def position(self) -> np.ndarray:
        """Return the position as a (3,) array [m]."""
        return np.array([self.x_m, self.y_m, self.z_m])
