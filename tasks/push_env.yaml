# PushEnv task space: 15 independent task parameters (paper, "Experiment Setup": object category and
# size per object, goal size and 2-D goal location per object category). Ranges are ours; see
# tasks/README.md for every choice and its reason. Lengths are metres in the table frame (origin at
# the centre of the table top, x away from the robot, y to the robot's left).
family: PushEnv
parameters:
  - {name: object0_category, kind: categorical, choices: [can, box, dish], unit: "-", meaning: "category of object slot 0 (always present, so every task has at least one object)"}
  - {name: object1_category, kind: categorical, choices: [none, can, box, dish], unit: "-", meaning: "category of object slot 1, or none for an empty slot"}
  - {name: object2_category, kind: categorical, choices: [none, can, box, dish], unit: "-", meaning: "category of object slot 2, or none for an empty slot"}
  - {name: object0_size, kind: continuous, low: 0.02, high: 0.035, unit: m, meaning: "footprint half-width of object 0; the category fixes the shape from it"}
  - {name: object1_size, kind: continuous, low: 0.02, high: 0.035, unit: m, meaning: "footprint half-width of object 1"}
  - {name: object2_size, kind: continuous, low: 0.02, high: 0.035, unit: m, meaning: "footprint half-width of object 2"}
  - {name: can_goal_size, kind: continuous, low: 0.04, high: 0.12, unit: m, meaning: "radius of the cans' goal region"}
  - {name: box_goal_size, kind: continuous, low: 0.04, high: 0.12, unit: m, meaning: "radius of the boxes' goal region"}
  - {name: dish_goal_size, kind: continuous, low: 0.04, high: 0.12, unit: m, meaning: "radius of the dishware's goal region"}
  - {name: can_goal_x, kind: continuous, low: -0.22, high: 0.22, unit: m, meaning: "x of the cans' goal centre"}
  - {name: can_goal_y, kind: continuous, low: -0.22, high: 0.22, unit: m, meaning: "y of the cans' goal centre"}
  - {name: box_goal_x, kind: continuous, low: -0.22, high: 0.22, unit: m, meaning: "x of the boxes' goal centre"}
  - {name: box_goal_y, kind: continuous, low: -0.22, high: 0.22, unit: m, meaning: "y of the boxes' goal centre"}
  - {name: dish_goal_x, kind: continuous, low: -0.22, high: 0.22, unit: m, meaning: "x of the dishware's goal centre"}
  - {name: dish_goal_y, kind: continuous, low: -0.22, high: 0.22, unit: m, meaning: "y of the dishware's goal centre"}

# Target tasks: fixed parameters w; initial placements stay random per episode (rho(s|w)).
targets:
  PushEnv-A:
    meaning: "multi-mode: a can, a box and a dish, each pushed to its own corner; the others are distractors to lift over"
    params: {object0_category: can, object1_category: box, object2_category: dish,
             object0_size: 0.03, object1_size: 0.03, object2_size: 0.03,
             can_goal_size: 0.06, box_goal_size: 0.06, dish_goal_size: 0.06,
             can_goal_x: 0.2, can_goal_y: 0.2, box_goal_x: 0.2, box_goal_y: -0.2,
             dish_goal_x: -0.2, dish_goal_y: 0.0}
  PushEnv-B:
    meaning: "single-mode: one box pushed to one goal"
    params: {object0_category: box, object1_category: none, object2_category: none,
             object0_size: 0.03, object1_size: 0.03, object2_size: 0.03,
             can_goal_size: 0.06, box_goal_size: 0.06, dish_goal_size: 0.06,
             can_goal_x: 0.0, can_goal_y: 0.0, box_goal_x: 0.2, box_goal_y: 0.0,
             dish_goal_x: 0.0, dish_goal_y: 0.0}
  PushEnv-C:
    meaning: "two cans gathered at one goal, and a box pushed into a wide goal at the table's centre (it starts at least 4 cm outside it)"
    params: {object0_category: can, object1_category: can, object2_category: box,
             object0_size: 0.025, object1_size: 0.025, object2_size: 0.035,
             can_goal_size: 0.07, box_goal_size: 0.12, dish_goal_size: 0.06,
             can_goal_x: -0.2, can_goal_y: -0.2, box_goal_x: 0.0, box_goal_y: 0.0,
             dish_goal_x: 0.0, dish_goal_y: 0.0}
