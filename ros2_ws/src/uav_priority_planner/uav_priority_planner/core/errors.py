"""Error types of the core. Each names what was wrong; all derive from PlannerError."""


class PlannerError(Exception):
    """Base class of every error raised by the core."""


class InvalidInputError(PlannerError, ValueError):
    """An argument or a record is malformed or out of range; the message names it."""


class MapLoadError(PlannerError):
    """A map file cannot be read or holds no usable building; the message names the file."""


class ConfigError(InvalidInputError):
    """A configuration file or value is invalid; the message names the key."""


class UnsafePlanError(PlannerError):
    """A plan fails the clearance check (core.safety); the message names the leg and obstacle."""
