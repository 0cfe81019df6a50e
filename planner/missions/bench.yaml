# Benchmark mission (`htmpc-stack bench`): the delivery round, then the EE holds a point at person 1 for up
# to 50 minutes, so the controller solves a non-empty window for the whole measurement (the planner
# never runs out of tasks). Same targets and bounds as delivery.yaml.
name: bench
window_size: 2
rounds: 1
tasks:
  - {kind: base_line, name: base_to_person_1, position: [0.0, 1.2], speed: 0.5, tolerance: 0.8, serves: person_1}
  - {kind: ee_target, name: person_1, position: [0.0, 2.0, 0.8], tolerance: 0.02, hold: 1.0}
  - {kind: base_line, name: base_to_person_2, position: [1.75, -0.703], speed: 0.5, tolerance: 0.8, serves: person_2}
  - {kind: ee_target, name: person_2, position: [2.5, -1.0, 0.8], tolerance: 0.02, hold: 1.0}
  - {kind: base_line, name: base_to_person_3, position: [-1.75, -0.703], speed: 0.5, tolerance: 0.8, serves: person_3}
  - {kind: ee_target, name: person_3, position: [-2.5, -1.0, 0.8], tolerance: 0.02, hold: 1.0}
  - {kind: base_line, name: base_back_to_person_1, position: [0.0, 1.2], speed: 0.5, tolerance: 0.8, serves: keep_busy}
  - {kind: ee_target, name: keep_busy, position: [0.0, 2.0, 0.8], tolerance: 0.02, hold: 3000.0}
