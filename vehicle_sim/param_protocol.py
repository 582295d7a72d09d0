"""The MAVLink parameter protocol, vehicle side, transport-free: the gains, limits and autopilot settings
of :data:`vehicle_sim.params.PARAM_TABLE` as REAL32 parameters.

A set is validated like the config file and takes effect at once (the vehicle swaps its frozen params); a
refused set is answered with the unchanged value and a notice, as the protocol prescribes.
"""

from __future__ import annotations

from dataclasses import dataclass

from vehicle_sim.errors import ParamError
from vehicle_sim.params import param_names, param_value, with_param
from vehicle_sim.vehicle import Vehicle

__all__ = ["ParamReply", "ParamProtocol"]


@dataclass(frozen=True)
class ParamReply:
    """One PARAM_VALUE to send."""

    name: str
    value: float
    index: int
    count: int


class ParamProtocol:
    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.names = param_names()

    def _reply(self, name: str) -> ParamReply:
        return ParamReply(
            name, param_value(self.vehicle.params, name), self.names.index(name), len(self.names)
        )

    def list_all(self) -> list[ParamReply]:
        """PARAM_REQUEST_LIST: every parameter, in index order."""
        return [self._reply(n) for n in self.names]

    def read(self, name: str, index: int) -> ParamReply | None:
        """PARAM_REQUEST_READ by ``index`` (≥ 0) or else by ``name``; None if unknown (there is no NACK)."""
        if index >= 0:
            return self._reply(self.names[index]) if index < len(self.names) else None
        return self._reply(name) if name in self.names else None

    def set(self, name: str, value: float) -> tuple[ParamReply | None, str | None]:
        """PARAM_SET: (the PARAM_VALUE to broadcast, a notice for STATUSTEXT or None)."""
        if name not in self.names:
            return None, f"Unknown parameter {name[:16]}"
        try:
            self.vehicle.set_params(with_param(self.vehicle.params, name, value))
        except ParamError as exc:
            return self._reply(name), str(exc)
        return self._reply(name), None
