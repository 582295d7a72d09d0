"""The simulator's exception hierarchy; the CLI maps each class to one line on stderr and an exit code."""

from __future__ import annotations

__all__ = ["VehicleSimError", "ConfigError", "ParamError", "LinkError"]


class VehicleSimError(Exception):
    """Base of every error vehicle_sim raises on purpose."""


class ConfigError(VehicleSimError, ValueError):
    """A bad configuration file or command-line value (CLI exit 2)."""


class ParamError(ConfigError):
    """A parameter name that does not exist or a value out of its range (answered on the wire, not fatal)."""


class LinkError(VehicleSimError):
    """A MAVLink or Zenoh endpoint that cannot be opened (CLI exit 3)."""
