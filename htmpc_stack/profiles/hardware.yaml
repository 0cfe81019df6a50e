# The robot on three machines, on an authenticated bus: the robot's onboard computer (the drivers, next to the UR
# controller and the Puma CAN bus), a compute workstation (the controller, the planner, the recorder, and the
# motion-capture bridge, which receives Motive's NatNet stream over the LAN) and the operator's laptop (its router,
# for the command-line tools). Every link is TLS with mutual authentication and every router enforces the access
# control generated from the key registry (security:). docs/DEPLOYMENT.md walks through it: the addresses, the
# certificates (htmpc-stack certs) and which files go to which machine, clock synchronisation, the firewall.
# Fill in each <placeholder> with your own value (a profile with one left is refused, naming each with its line),
# then on the robot `htmpc-stack check --profile hardware --host robot` before anything moves, then on each
# machine `htmpc-stack up --profile hardware --host <robot|compute>` and on the operator's laptop
# `htmpc-stack demo --profile hardware --host operator` (or `up`).
robot: mm1
lease_ms: 2000
hosts:
  robot:
    router:
      - tls/<the robot computer's LAN address>:7447   # where the other machines' routers connect
      - tls/127.0.0.1:7447                            # the robot's own processes
    processes: [router_robot, ur10, ridgeback]
  compute:
    router: [tls/127.0.0.1:7447]
    connect: [robot]
    processes: [router_compute, recorder, mocap, htmpc, planner]
  operator:
    router: [tls/127.0.0.1:7447]
    connect: [robot]
    processes: [router_operator]
security:
  certs: <this machine's certificates folder, e.g. /etc/htmpc/certs>
groups:
  - [router_robot, router_compute, router_operator]
  - [recorder]
  - [ur10, ridgeback, mocap]
  - [htmpc]
  - [planner]
processes:
  router_robot:
    module: htmpc_stack.router
    restart: {max_restarts: 3, backoff_s: 1.0}   # its clients reconnect by themselves
  router_compute:
    module: htmpc_stack.router
    restart: {max_restarts: 3, backoff_s: 1.0}
  router_operator:
    module: htmpc_stack.router
    restart: {max_restarts: 3, backoff_s: 1.0}
  recorder:
    module: recordings.recorder
  ur10:
    module: drivers.ur10
    hardware: true          # never restarted; its exit stops the robot's share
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
      after_command_loss: hold   # a lost command stream (a cut link) holds the robot until plan resume
  ridgeback:
    module: drivers.ridgeback
    hardware: true
    settings:
      backend: can
      can_interface: socketcan
      can_channel: <the Puma bus's SocketCAN interface, e.g. can0>
      can_bitrate: 1000000
      resume_after_fault: false
      after_command_loss: hold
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
