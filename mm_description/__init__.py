"""Description of the mobile manipulator: a holonomic Clearpath Ridgeback base carrying a UR10 arm.

The bottom layer of the project: it depends on numpy only, so a safety process (a driver) learns a
limit without loading the optimiser or the physics engine. Every package that needs a joint name, a
limit, a dimension or a frame convention reads it here; nothing else states one.
"""
