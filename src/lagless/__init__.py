"""lagless: model-mediated teleoperation under large communication delay."""

from lagless.errors import ConfigError, DecodeError, LaglessError, LinkError, RateError

__all__ = ["ConfigError", "DecodeError", "LaglessError", "LinkError", "RateError", "__version__"]
__version__ = "0.1.0"
