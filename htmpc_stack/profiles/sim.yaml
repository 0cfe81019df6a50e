# The simulated stack: MuJoCo plant behind the sim backends of the drivers and the mocap bridge.
# Edit backends, rates and endpoints here; nothing else in the stack knows which backend runs.
robot: mm1
router: tcp/127.0.0.1:7447
lease_ms: 2000
groups:
  - [router]
  - [simplant]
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
  ur10:
    module: drivers.ur10
    settings: {backend: sim}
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
      mission: delivery         # planner/missions/delivery.yaml; none: idle until `htmpc-stack say`
      # scene: delivery         # planner/scenes/delivery.yaml: the people and places instructions name
      # instruction: "deliver to Yellow, Red, then Blue"   # planned and run at start instead of the mission
      on_plant_restart: stop    # a plant restart (the world reset) stops the mission; resume: re-anchor, go on
