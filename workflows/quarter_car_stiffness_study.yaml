# yaml-language-server: $schema=study.schema.json
# A study: which components the head acceleration needs, over the main
# spring's and the seat's stiffness (5 x 5 cases).
#
#   fmu-moda batch workflows/quarter_car_stiffness_study.yaml -o out/stiffness
#
# The paper's values (k_s 15555 N/m, k_e 70000 N/m) lie inside both ranges.

study: head acceleration over the suspension and seat stiffness
workflow: quarter_car_head_acceleration.yaml
vary:
  Suspension.k_s: {from: 5000, to: 50000, num: 5, scale: log}    # N/m
  Seat.k_e: {from: 20000, to: 200000, num: 5, scale: log}        # N/m
