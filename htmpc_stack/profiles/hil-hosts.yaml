# hil.yaml on three machines: the robot's onboard computer (simplant and the UR and Ridgeback emulators
# standing in for the robot, the drivers), a compute workstation (the controller, the planner, the recorder) and
# the motion-capture PC, where the operator works too (the Motive emulator, the motion-capture bridge, the CLI).
# A router per machine; every process is a client of its own machine's router; the compute and operator routers
# connect to the robot's (docs/DEPLOYMENT.md). The addresses are those of the test lab (htmpc_stack/netns.py:
# robot 10.21.0.1, compute 10.21.0.2, operator 10.21.0.3); on real machines, put theirs. Start each machine's
# share there: `htmpc-stack up --profile hil-hosts --host robot`, `... --host compute`, and on the operator's
# machine `htmpc-stack demo --profile hil-hosts --host operator` (the mission and its summary). The bus is open
# (no security:); hardware.yaml shows the same deployment with TLS and access control.
robot: mm1
lease_ms: 2000
hosts:
  robot:
    router: [tcp/10.21.0.1:7447, tcp/127.0.0.1:7447]   # the LAN, where the other routers connect; loopback
    processes: [router_robot, simplant, ur_emulator, ridgeback_emulator, ur10, ridgeback]
  compute:
    router: [tcp/127.0.0.1:7447]
    connect: [robot]
    processes: [router_compute, recorder, htmpc, planner]
  operator:
    router: [tcp/127.0.0.1:7447]
    connect: [robot]
    processes: [router_operator, mocap_emulator, mocap]
groups:
  - [router_robot, router_compute, router_operator]
  - [recorder]
  - [simplant]
  - [ur_emulator, ridgeback_emulator, mocap_emulator]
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
  simplant:
    module: simplant.node
    settings: {}
  ur_emulator:
    module: emulators.ur.node
    settings: {series: cb3, rtde_port: 30004, secondary_port: 30002, dashboard_port: 29999}
  ridgeback_emulator:
    module: emulators.ridgeback.node
    settings: {rate_hz: 100.0, slcan_port: 29537, setpoint_timeout_s: 0.2}
  mocap_emulator:
    module: emulators.mocap.node
    settings: {protocols: [natnet], natnet_command_port: 1510, natnet_data_port: 1511, rate_hz: 120.0,
               up_axis: y, base_body: base}
  ur10:
    module: drivers.ur10
    hardware: true
    settings:
      backend: rtde
      host: 127.0.0.1         # the UR controller (its emulator, on the robot's computer)
      rtde_port: 30004
      secondary_port: 30002
      dashboard_port: 29999
      program: send
      rtde_rate_hz: 125.0
      after_command_loss: hold   # the controller on another machine: a lost stream holds until plan resume
  ridgeback:
    module: drivers.ridgeback
    hardware: true
    settings:
      backend: can
      can_interface: slcan_tcp
      can_channel: socket://127.0.0.1:29537
      can_bitrate: 1000000
      wheel_timeout_s: 0.5
      after_command_loss: hold
  mocap:
    module: mocap_bridge
    hardware: true
    settings:
      backend: natnet
      natnet_host: 127.0.0.1  # Motive (its emulator) on this same machine
      natnet_command_port: 1510
      up_axis: y
      base_body: base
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
