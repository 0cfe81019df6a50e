# The whole stack on the real protocols: the UR10 driver on RTDE + URScript (backend rtde), the Ridgeback
# driver on Puma CAN over SLCAN (backend can), the motion-capture bridge on OptiTrack NatNet (backend natnet),
# against three emulators that stand in for the hardware and move simplant (the UR controller on its arm, the
# four Puma motor drivers on its base, Motive on its base and people). Same physics, same mission as sim.yaml.
# The hardware profile (hardware.yaml) has the same drivers, controller and planner without simplant
# and the emulators; only addresses differ.
robot: mm1
router: tcp/127.0.0.1:7447
lease_ms: 2000
groups:
  - [router]
  - [simplant]
  - [ur_emulator, ridgeback_emulator, mocap_emulator]
  - [ur10, ridgeback, mocap]
  - [htmpc]
  - [planner]
processes:
  router:
    module: htmpc_stack.router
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
    hardware: true          # never restarted; its exit stops the stack
    settings:
      backend: rtde
      host: 127.0.0.1         # the UR controller
      rtde_port: 30004
      secondary_port: 30002
      dashboard_port: 29999
      program: send           # the driver sends htmpc_speedj (running: it already runs on the pendant)
      rtde_rate_hz: 125.0     # CB3; 500 for an e-Series
  ridgeback:
    module: drivers.ridgeback
    hardware: true
    settings:
      backend: can
      can_interface: slcan_tcp                # on the robot: socketcan (SLCAN over TCP, read in chunks, stamped)
      can_channel: socket://127.0.0.1:29537   # on the robot: can0
      can_bitrate: 1000000
      wheel_timeout_s: 0.5    # the robot's 0.2 s is too tight for emulators on a shared machine (their stalls)
  mocap:
    module: mocap_bridge
    hardware: true          # a device process: probed by htmpc-stack check, never restarted
    settings:
      backend: natnet
      natnet_host: 127.0.0.1  # the Motive PC
      natnet_command_port: 1510
      up_axis: y              # Motive's streaming setting
      base_body: base         # the rigid body on the robot's base
  htmpc:
    module: htmpc.node
    nice: -10               # needs privileges; without them the supervisor says so and runs it at 0
    settings:
      rate_hz: 100.0
      control_rate_hz: 10.0
      base_speed_limit_m_s: 0.5   # delivery demo bound
      realtime_priority: 20       # SCHED_FIFO control thread where allowed, else a warning
  planner:
    module: planner.node
    settings:
      mission: delivery         # planner/missions/delivery.yaml
      on_plant_restart: stop
