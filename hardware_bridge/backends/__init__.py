"""Backends: ``sim`` (simulated plant), ``can`` (CANopen CiA 402), ``serial`` (motion card)."""

from __future__ import annotations

from typing import Any

from hardware_bridge.backends.base import Backend
from hardware_bridge.config import BridgeConfig


def make_backend(config: BridgeConfig, **kwargs: Any) -> Backend:
    """The backend named by ``backend.type``; ``kwargs`` go to its constructor (e.g. an
    injected ``clock`` or, for CAN, a ``bus_factory``)."""
    if config.backend_type == "sim":
        from hardware_bridge.backends.sim import SimBackend

        return SimBackend(config, **kwargs)
    if config.backend_type == "can":
        from hardware_bridge.backends.can_backend import CanBackend

        return CanBackend(config, **kwargs)
    if config.backend_type == "serial":
        from hardware_bridge.backends.serial_backend import SerialBackend

        return SerialBackend(config, **kwargs)
    raise ValueError(f"unknown backend type {config.backend_type!r}")
