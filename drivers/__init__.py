"""Drivers of the mobile manipulator: ``drivers.ur10`` (arm) and ``drivers.ridgeback`` (base).

Each driver is one process with one interface and several backends (``sim`` talks to simplant; the
RTDE and CAN backends follow), chosen by the profile setting ``backend``. The safety logic they share
lives here without Zenoh: :mod:`drivers.axis_limits`, :mod:`drivers.limiter`, :mod:`drivers.watchdog`, and
:mod:`drivers.decimator` (readings kept by their stamps); :mod:`drivers.velocity_driver` is the process
structure both drivers are built on, in real time or in lockstep with the simulated plant.
"""
