# python -m collect --scenes kitchens [overrides]
# Random-policy transitions into Parquet (training) and MCAP (inspection) shards.
defaults:
  - world: default
  - _self_

scenes: kitchens          # names and groups, comma-separated: kitchens, living_rooms, bedrooms, bathrooms, all, kitchen_03, ...
split: null               # null keeps every scene (each scene has its own split); train | val | test keeps only that split
episodes_per_scene: 8
steps_per_episode: 50
resolution: 64            # square images; the paper uses 224
episodes_per_shard: 8     # the unit of work and of resume; bounds a shard to episodes_per_shard * steps_per_episode rows
format: both              # parquet | mcap | both
workers: 1                # simulator processes on this machine (1 or more)
shards: null              # "A:B" collects only shards A..B-1 (for Hydra launchers: -m shards=0:10,10:20)
                          # collectors sharing one out split its shards: each shard is collected once, under a lock
seed: 0
out: datasets/${slug:${scenes}}${split_suffix:${split}}
progress: true

episode:
  objects_min: 4
  objects_max: 8
  spawn_radius_m: 2.0     # objects appear on free floor within this distance of the agent
  policy:
    push_when_visible: 0.6  # with an object in reach, push it with this probability
    weights:                # otherwise sample an action with these relative weights
      MoveAhead: 4.0
      RotateLeft: 1.5
      RotateRight: 1.5
      LookDown: 0.5
      LookUp: 0.5
      PushAhead: 1.0
      PushBack: 1.0
      PushRight: 1.0
      PushLeft: 1.0
      End: 0.0

world:
  camera:
    resolution: ${resolution}

hydra:
  run:
    dir: outputs/collect/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/collect-multirun/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
