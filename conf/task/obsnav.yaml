# The tasks are this config group (task=obsnav|objplace); rl.tasks generates and loads their episodes.
# ObsNav: reach a point whose every path is blocked by movable obstacles.
name: obsnav
label: ObsNav
