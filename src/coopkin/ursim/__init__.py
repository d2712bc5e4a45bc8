"""A protocol-level simulated UR controller backed by coopkin's MuJoCo arm (``coopkin ursim``).

Built from the protocol code in :mod:`coopkin.ur` (RTDE codec, URScript language) and the physics in
:mod:`coopkin.sim` / :mod:`coopkin.robots.sim`. Start one with :func:`coopkin.ursim.main.serve`; it
listens like a real controller: dashboard 29999, URScript 30001/30002/30003, RTDE 30004. Modules:
``arm`` (motion layer), ``cartesian`` and ``blends`` (tool-space moves, blend radii), ``controller``
(real-time loop) with ``program_control`` (program and safety states), ``registers`` and
``watchdog`` (RTDE registers, RTDE watchdogs), ``snapshot`` (one cycle's RTDE outputs), ``runtime``
(URScript interpreter and built-ins), ``rtde_server``, ``script_server`` with ``primary`` and
``realtime`` (the state packages of 30001-30003), ``dashboard``, ``tcp`` (shared server plumbing),
``team`` (several controllers in one world), ``main`` (start and serve).
"""
