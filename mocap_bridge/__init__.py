"""Motion-capture bridge: base pose (``state/base/pose``) and tracked bodies (``mocap/bodies/<name>``).

Run: ``python -m mocap_bridge --profile sim``. One interface, several backends chosen by the
profile setting ``backend``: ``sim`` (simplant's truth with noise and latency); NatNet and VRPN next.
"""
