# The tasks are this config group (task=obsnav|objplace); rl.tasks generates and loads their episodes.
# ObsNav: reach a point whose every path is blocked by movable obstacles.
name: obsnav
label: ObsNav
rewards:             # decrease of the static geodesic to the target, plus:
  step: -0.01
  success: 10.0
  opened: 0.5        # a push that opens a path to the target
  closed: -0.5       # a push that closes it
