# The delivery scene (REFERENCE.md "Delivery tasks"; simplant/scene.py): three people to serve, six chairs,
# one pick-up place. World frame: x, y on the floor, z up [m]; the robot starts at the origin.
#
# People: the paper's Fig. 1 names them by colour. Red, Blue and Yellow are the delivery mission's three
# people, in its serving order (planner/missions/delivery.yaml: person_1, person_2, person_3). `position` is
# the hand-over point (the EE target's x, y); `height` its z. In simplant each person is a mocap body
# (person_1..3) standing `body_standoff` = 0.35 m beyond the hand-over point, away from the origin
# (simplant.scene.PERSON_STANDOFF_M); Scene.update(body, position) moves the hand-over point with the body.
# `heading` is the single-task architecture's base heading there [rad] (the authors' values).
#
# Chairs: static bodies chair_1..6 of simplant; each answers to "chair" too, so "the chair" is ambiguous.
#
# Pick-up place: simplant has no table, so the table is a place of the plan only (no body): at (1.2, 0),
# 1.2 m in front of the start. Why there: the base target of every EE target lies 0.8 m short of it toward
# the origin, so a place must be more than 0.8 m from the origin; at 1.2 m the base drives only 0.4 m to
# pick up, the table is inside the ring of chairs (>= 2 m from each) and clear of the people (>= 1.6 m
# from each hand-over point), and its z, 0.8 m, is the hand-over height the arm already holds.
name: delivery
entities:
  - {name: Red, kind: person, aliases: [red person, person 1, person_1], position: [0.0, 2.0], height: 0.8,
     body: person_1, body_standoff: 0.35, heading: 0.0}
  - {name: Blue, kind: person, aliases: [blue person, person 2, person_2], position: [2.5, -1.0], height: 0.8,
     body: person_2, body_standoff: 0.35, heading: -1.57}
  - {name: Yellow, kind: person, aliases: [yellow person, person 3, person_3], position: [-2.5, -1.0], height: 0.8,
     body: person_3, body_standoff: 0.35, heading: 1.57}
  - {name: table, kind: place, aliases: [pick-up table, pickup table, pick-up place, counter], position: [1.2, 0.0],
     height: 0.8}
  - {name: chair 1, kind: object, aliases: [chair, chair_1, chair one], position: [0.0, -3.0], body: chair_1}
  - {name: chair 2, kind: object, aliases: [chair, chair_2, chair two], position: [-3.25, -1.0], body: chair_2}
  - {name: chair 3, kind: object, aliases: [chair, chair_3, chair three], position: [-3.25, 1.0], body: chair_3}
  - {name: chair 4, kind: object, aliases: [chair, chair_4, chair four], position: [0.0, 3.0], body: chair_4}
  - {name: chair 5, kind: object, aliases: [chair, chair_5, chair five], position: [3.25, 1.0], body: chair_5}
  - {name: chair 6, kind: object, aliases: [chair, chair_6, chair six], position: [3.25, -1.0], body: chair_6}
