# python -m sim.show scene=kitchen_01 out=view.png [world.camera.resolution=128 ...]
defaults:
  - world: default
  - _self_
scene: kitchen_01
out: view.png
objects: 6        # movable objects spawned near the agent
variants: [1, 2, 3, 4, 5]
seed: 0
