# Delivery to three people, one round, hierarchical-task architecture (HT-Arch, window L = 2).
# REFERENCE.md "Delivery tasks": EE targets (0, 2), (2.5, -1), (-2.5, -1) at z 0.8 m, served in that
# order; each base target 0.8 m from its EE target toward the origin, reached along straight lines at
# 0.5 m/s with tolerance 0.8 m; EE tolerance 0.02 m, hold 1.0 s. The demo's 0.5 m/s base velocity limit
# is a controller bound: htmpc `base_speed_limit_m_s` in the profile.
name: delivery
window_size: 2
rounds: 1
tasks:
  - {kind: base_line, name: base_to_person_1, position: [0.0, 1.2], speed: 0.5, tolerance: 0.8, serves: person_1}
  - {kind: ee_target, name: person_1, position: [0.0, 2.0, 0.8], tolerance: 0.02, hold: 1.0}
  - {kind: base_line, name: base_to_person_2, position: [1.75, -0.703], speed: 0.5, tolerance: 0.8, serves: person_2}
  - {kind: ee_target, name: person_2, position: [2.5, -1.0, 0.8], tolerance: 0.02, hold: 1.0}
  - {kind: base_line, name: base_to_person_3, position: [-1.75, -0.703], speed: 0.5, tolerance: 0.8, serves: person_3}
  - {kind: ee_target, name: person_3, position: [-2.5, -1.0, 0.8], tolerance: 0.02, hold: 1.0}
