# TidyEnv task space: 12 independent task parameters (paper, "Experiment Setup": object properties,
# a categorical destination per object category, and the rack height). Ranges are ours; see
# tasks/README.md. Two racks stand at the table's left (rack0) and right (rack1) edges.
family: TidyEnv
parameters:
  - {name: object0_category, kind: categorical, choices: [can, box, dish], unit: "-", meaning: "category of object slot 0 (always present)"}
  - {name: object1_category, kind: categorical, choices: [none, can, box, dish], unit: "-", meaning: "category of object slot 1, or none for an empty slot"}
  - {name: object2_category, kind: categorical, choices: [none, can, box, dish], unit: "-", meaning: "category of object slot 2, or none for an empty slot"}
  - {name: object0_size, kind: continuous, low: 0.02, high: 0.03, unit: m, meaning: "footprint half-width of object 0"}
  - {name: object1_size, kind: continuous, low: 0.02, high: 0.03, unit: m, meaning: "footprint half-width of object 1"}
  - {name: object2_size, kind: continuous, low: 0.02, high: 0.03, unit: m, meaning: "footprint half-width of object 2"}
  - {name: can_destination, kind: categorical, choices: [table, rack0_top, rack0_under, rack1_top, rack1_under], unit: "-", meaning: "where cans belong: stay on the table, or on top of / beneath a rack"}
  - {name: box_destination, kind: categorical, choices: [table, rack0_top, rack0_under, rack1_top, rack1_under], unit: "-", meaning: "where boxes belong"}
  - {name: dish_destination, kind: categorical, choices: [table, rack0_top, rack0_under, rack1_top, rack1_under], unit: "-", meaning: "where dishware belongs"}
  - {name: rack0_height, kind: continuous, low: 0.06, high: 0.2, unit: m, meaning: "height of rack 0's shelf above the table (low shelves leave no room to insert beneath)"}
  - {name: rack1_height, kind: continuous, low: 0.06, high: 0.2, unit: m, meaning: "height of rack 1's shelf above the table"}
  - {name: rack_length, kind: continuous, low: 0.16, high: 0.28, unit: m, meaning: "length of both shelves along x (the racks' shape)"}

targets:
  TidyEnv-A:
    meaning: "multi-mode: a can placed on top of rack 0, a box inserted beneath rack 1, a dish left on the table"
    params: {object0_category: can, object1_category: box, object2_category: dish,
             object0_size: 0.025, object1_size: 0.025, object2_size: 0.025,
             can_destination: rack0_top, box_destination: rack1_under, dish_destination: table,
             rack0_height: 0.1, rack1_height: 0.18, rack_length: 0.24}
  TidyEnv-B:
    meaning: "single-mode: one box placed on top of rack 0"
    params: {object0_category: box, object1_category: none, object2_category: none,
             object0_size: 0.025, object1_size: 0.025, object2_size: 0.025,
             can_destination: table, box_destination: rack0_top, dish_destination: table,
             rack0_height: 0.1, rack1_height: 0.1, rack_length: 0.24}
  TidyEnv-C:
    meaning: "two objects to two racks: a can on top of rack 1 and a dish beneath rack 0"
    params: {object0_category: can, object1_category: dish, object2_category: none,
             object0_size: 0.025, object1_size: 0.025, object2_size: 0.025,
             can_destination: rack1_top, box_destination: table, dish_destination: rack0_under,
             rack0_height: 0.18, rack1_height: 0.1, rack_length: 0.24}
