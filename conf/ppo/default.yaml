# ppo=default: rl.ppo.PPOConfig's defaults, the recipe every record made before ppo=paper used
# (Adam eps 1e-5, lr decaying to 0 over the run's own length, advantages normalised per minibatch,
# value loss unclipped, L_NIE averaged over counted slots). It sets nothing: the schema's defaults are it.
