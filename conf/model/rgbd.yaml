# The zoo's models are this config group (schema: nie_models.zoo.ZooModel); each file sets only
# what differs from nie_models.policy.ModelSettings.
name: rgbd
label: PPO
about: "PPO baseline: RGB and depth CNNs, goal, GRU"
row: 1
