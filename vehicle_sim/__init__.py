"""vehicle_sim: a SITL-style quadrotor simulator that real MAVLink ground stations can fly.

Layers, inside out: :mod:`~vehicle_sim.params` (frozen config), :mod:`~vehicle_sim.dynamics` (rigid body),
:mod:`~vehicle_sim.motors` and :mod:`~vehicle_sim.controller` (FCND cascade), :mod:`~vehicle_sim.navigation`,
:mod:`~vehicle_sim.mission`, :mod:`~vehicle_sim.mission_exec` and :mod:`~vehicle_sim.autopilot`
(ArduCopter-like modes), :mod:`~vehicle_sim.vehicle` (one fixed-step vehicle); at the edges
:mod:`~vehicle_sim.mavlink_codec`, :mod:`~vehicle_sim.mission_protocol`, :mod:`~vehicle_sim.server`,
:mod:`~vehicle_sim.transport`, :mod:`~vehicle_sim.truth_zenoh` and :mod:`~vehicle_sim.cli`.
"""
