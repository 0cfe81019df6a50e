# The simulated stack in lockstep: deterministic and faster than real time. The controller drives simulated
# time (one instant every 10 ms of it): for each instant it waits for the state, pose and window stamped with
# it, commands, and asks the plant to step once those commands have reached it. Two runs are identical.
# Same processes and order as sim.yaml; every node that touches time follows the plant's clock.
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
    settings: {lockstep: true}
  ur10:
    module: drivers.ur10
    settings: {backend: sim, lockstep: true}
  ridgeback:
    module: drivers.ridgeback
    settings: {backend: sim, lockstep: true}
  mocap:
    module: mocap_bridge
    settings: {backend: sim, lockstep: true}
  htmpc:
    module: htmpc.node
    settings: {lockstep: true, rate_hz: 100.0, control_rate_hz: 10.0, base_speed_limit_m_s: 0.5}
  planner:
    module: planner.node
    settings: {mission: delivery, lockstep: true}
