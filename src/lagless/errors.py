"""The package's error types.

Every error raised on purpose by lagless derives from :class:`LaglessError`, and also from
the builtin exception it means, so callers may catch either.
"""

__all__ = ["ConfigError", "DecodeError", "LaglessError", "LinkError", "RateError", "ResultError"]


class LaglessError(Exception):
    """Root of all lagless errors."""


class ConfigError(LaglessError, ValueError):
    """A parameter, configuration or command-line value is invalid."""


class RateError(ConfigError):
    """A rate is not an integer number of base ticks."""


class DecodeError(LaglessError, ValueError):
    """Bytes from outside (a packet, a file) could not be decoded."""


class LinkError(LaglessError, RuntimeError):
    """A link was used wrongly (for example, sending on a closed link)."""


class ResultError(LaglessError, RuntimeError):
    """A run ended, but its result could not be computed or written; what it recorded was
    kept (the command line exits with status 3)."""
