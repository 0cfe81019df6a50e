# The simulated stack with the UR10 on the real protocol: the UR10 driver's backend is `rtde`, talking RTDE
# (30004) and URScript (30002) to the UR controller emulator, whose joints are simplant's arm (plant/cmd/arm,
# plant/state/arm). The base and the mocap stay on their sim backends. Same physics as sim.yaml.
robot: mm1
router: tcp/127.0.0.1:7447
lease_ms: 2000
groups:
  - [router]
  - [simplant]
  - [ur_emulator]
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
  ur_emulator:
    module: emulators.ur.node
    settings: {series: cb3, rtde_port: 30004, secondary_port: 30002, dashboard_port: 29999}
  ur10:
    module: drivers.ur10
    hardware: true          # as on the robot: never restarted; its exit stops the stack
    settings:
      backend: rtde
      host: 127.0.0.1
      rtde_port: 30004
      secondary_port: 30002
      program: send           # the driver sends htmpc_speedj on start (running: it already runs on the pendant)
      program_watchdog_s: 0.1 # the program stops the arm when the command counter stalls this long
      rtde_rate_hz: 125.0     # CB3; 500 for an e-Series
      resume_after_fault: false
      echo_timeout_s: 1.0     # while commanding, the program's counter echo must move this often (>= program_watchdog_s)
      dashboard_port: 29999
      use_dashboard: true     # at start, log robot mode, safety status and program state (read only by default)
      auto_power_on: false    # true: power the arm on and release its brakes over the Dashboard at start
      startup_timeout_s: 30.0 # the controller must answer (retried every reconnect_period_s) within this, else exit 3
  ridgeback:
    module: drivers.ridgeback
    settings: {backend: sim}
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
