"""``python -m vehicle_sim``: run the simulator behind one or more MAVLink links.

``main(argv)`` parses the command line into a :class:`SimConfig` and calls :func:`run`. Bad input gives one
line on stderr and exit code 2; an endpoint that cannot be opened gives exit code 3.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from dataclasses import fields
from pathlib import Path
from typing import NoReturn

from vehicle_sim.config import SimConfig
from vehicle_sim.errors import ConfigError, LinkError, VehicleSimError
from vehicle_sim.runtime import Simulation

__all__ = ["SimConfig", "main", "run", "parse_args"]

log = logging.getLogger("vehicle_sim")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="python -m vehicle_sim",
        description="A SITL-style quadrotor that MAVLink ground stations can fly (docs/vehicle_sim.md).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    for f in fields(SimConfig):
        flag = "--" + f.name.replace("_", "-")
        helptext = f.metadata["help"]
        if f.name in ("mavlink", "zenoh_listen", "zenoh_connect"):
            shown = " ".join(f.default) if isinstance(f.default, tuple) and f.default else "none"
            p.add_argument(
                flag, action="append", default=argparse.SUPPRESS, help=f"{helptext} (default: {shown})"
            )
        elif f.name in ("system_id", "component_id"):
            p.add_argument(flag, type=int, default=f.default, help=helptext)
        elif f.name in ("vehicle_config", "signing_key"):
            p.add_argument(flag, type=Path, default=f.default, help=helptext)
        elif f.name in ("vehicle_id", "log_level"):
            p.add_argument(flag, default=f.default, help=helptext)
        else:
            p.add_argument(flag, type=float, default=f.default, help=helptext)
    return p


class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _ArgError(message)


def parse_args(argv: list[str] | None) -> SimConfig:
    """The command line as a validated :class:`SimConfig` (``--help`` prints and exits)."""
    ns = _parser().parse_args(argv)
    kwargs = vars(ns)
    for name in ("mavlink", "zenoh_listen", "zenoh_connect"):
        if name in kwargs:  # given at least once: replaces the default list
            kwargs[name] = tuple(kwargs[name])
    return SimConfig(**kwargs)


def run(cfg: SimConfig, *, stop: threading.Event | None = None) -> int:
    """Run until SIGINT/SIGTERM, ``stop`` or ``cfg.duration_s``; returns the exit code (0).

    A ``stop`` set from another thread is seen within one frame (20 ms of simulated time) or at the next
    inbound message; the signals stop it at once.
    """
    logging.basicConfig(level=cfg.log_level.upper(), format="vehicle_sim %(levelname)s %(name)s: %(message)s")
    stop = stop if stop is not None else threading.Event()
    sim = Simulation(cfg)

    def stop_now(*_: object) -> None:
        stop.set()
        sim.wake()

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, stop_now)
    sim.open()
    print(
        f"vehicle_sim: ready, system {cfg.system_id}, links {', '.join(cfg.mavlink)}, "
        f"speedup {cfg.speedup:g}",
        file=sys.stderr,
        flush=True,
    )
    try:
        sim.run(stop)
    finally:
        sim.close()
        print(f"vehicle_sim: {sim.summary()}", file=sys.stderr, flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        cfg = parse_args(argv)
        return run(cfg)
    except (_ArgError, ConfigError) as exc:
        print(f"vehicle_sim: error: {exc}", file=sys.stderr)
        return 2
    except LinkError as exc:
        print(f"vehicle_sim: error: {exc}", file=sys.stderr)
        return 3
    except VehicleSimError as exc:
        print(f"vehicle_sim: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
