# python -m sim.show scene=kitchen_01 out=view.png [objects=8 world.camera.resolution=128 ...]
# Every setting, with its default and what it means: sim.show.ShowConfig (world.*: sim.config.WorldConfig).
defaults:
  - show_schema
  - _self_
