"""Ridgeback base driver: base-frame twist commands in (``cmd/base/twist``), wheel odometry out (``state/base/odom``).

Run: ``python -m drivers.ridgeback --profile sim``. Backends: ``sim`` (simplant),
``can`` (the four Puma motor drivers; docs/RIDGEBACK_CAN.md).
"""
