# The simulated stack with the Ridgeback base on the real protocol: the Ridgeback driver's backend is `can`,
# talking Puma CAN (SLCAN over TCP, as python-can's slcan interface reaches a serial adapter) to the Ridgeback
# emulator, whose four Puma drivers (FL 5, FR 4, RL 2, RR 3) turn simplant's base (plant/cmd/base,
# plant/state/base). The UR10 and the mocap stay on their sim backends. Same physics as sim.yaml.
robot: mm1
router: tcp/127.0.0.1:7447
lease_ms: 2000
groups:
  - [router]
  - [simplant]
  - [ridgeback_emulator]
  - [ur10, ridgeback, mocap]
  - [htmpc]
  - [planner]
processes:
  router:
    module: htmpc_stack.router
  simplant:
    module: simplant.node
    restart: {max_restarts: 2, backoff_s: 1.0}
    settings: {}
  ridgeback_emulator:
    module: emulators.ridgeback.node
    settings:
      rate_hz: 100.0            # the drivers' control tick
      slcan_port: 29537         # the bus as SLCAN over TCP (python-can slcan, channel socket://127.0.0.1:29537)
      setpoint_timeout_s: 0.2   # each driver stops its motor when no set-point came for this long
  ur10:
    module: drivers.ur10
    settings: {backend: sim}
  ridgeback:
    module: drivers.ridgeback
    hardware: true              # as on the robot: never restarted; its exit stops the stack
    settings:
      backend: can
      can_interface: slcan_tcp  # SLCAN over TCP read in chunks, each frame stamped by the adapter (robot: socketcan)
      can_channel: socket://127.0.0.1:29537
      can_bitrate: 1000000
      wheel_timeout_s: 0.5    # the robot's 0.2 s is too tight for emulators on a shared machine (their stalls)
  mocap:
    module: mocap_bridge
    settings: {backend: sim}
  htmpc:
    module: htmpc.node
    nice: -10               # needs privileges; without them the supervisor says so and runs it at 0
    restart: {max_restarts: 2, backoff_s: 1.0}
    settings:
      rate_hz: 100.0
      control_rate_hz: 10.0
      base_speed_limit_m_s: 0.5   # delivery demo bound
      realtime_priority: 20       # SCHED_FIFO control thread where allowed, else a warning
  planner:
    module: planner.node
    settings:
      mission: delivery         # planner/missions/delivery.yaml
      on_plant_restart: stop    # a plant restart (the world reset) stops the mission; resume: re-anchor, go on
