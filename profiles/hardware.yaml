# The robot: the same drivers, motion-capture bridge, controller and planner as profiles/hil.yaml, without
# simplant and the emulators. Fill in each <placeholder> with your robot's own value (a profile with one left is
# refused, naming each with its line), then `htmpc-stack check --profile hardware` before anything moves, then
# `htmpc-stack demo --profile hardware` (or `up`). Every process runs on the robot's PC; the stack's own bus stays
# on its loopback.
robot: mm1
router: tcp/127.0.0.1:7447
lease_ms: 2000
groups:
  - [router]
  - [ur10, ridgeback, mocap]
  - [htmpc]
  - [planner]
processes:
  router:
    module: htmpc_stack.router
  ur10:
    module: drivers.ur10
    hardware: true          # never restarted; its exit stops the stack
    settings:
      backend: rtde
      host: <UR10 controller IP address>
      rtde_port: 30004
      secondary_port: 30002
      dashboard_port: 29999
      program: send           # or running: htmpc_speedj already runs on the pendant
      rtde_rate_hz: <125.0 for a CB3, 500.0 for an e-Series>
      auto_power_on: false    # power on and release the brakes on the pendant
      resume_after_fault: false
  ridgeback:
    module: drivers.ridgeback
    hardware: true
    settings:
      backend: can
      can_interface: socketcan
      can_channel: <the Puma bus's SocketCAN interface, e.g. can0>
      can_bitrate: 1000000
      resume_after_fault: false
  mocap:
    module: mocap_bridge
    hardware: true
    settings:
      backend: natnet         # or vrpn with vrpn_host / vrpn_port
      natnet_host: <the Motive PC's IP address>
      natnet_command_port: 1510
      up_axis: <y or z, as Motive streams>
      base_body: <the name of the rigid body on the robot's base>
      bodies: []              # the people and objects to publish by name; empty: every body Motive streams
  htmpc:
    module: htmpc.node
    nice: -10
    settings:
      rate_hz: 100.0
      control_rate_hz: 10.0
      base_speed_limit_m_s: 0.5
      realtime_priority: 20
  planner:
    module: planner.node
    settings:
      mission: delivery
      on_plant_restart: stop
