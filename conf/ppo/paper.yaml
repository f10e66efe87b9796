# ppo=paper: PPO as the paper's public code has it (KuoHaoZeng/Interactive_Visual_Navigation on
# AllenAct 0.2.2), where it differs from ppo=default. Its 80 envs and 10M steps are rl.train's
# num_envs and total_steps: a suite says what it uses on a 2-core machine.
adam_eps: 1.0e-8
lr_horizon: 10000000         # linear decay over the paper's 10M steps: nearly constant at CPU budgets
advantage_norm: rollout
value_clip: 0.1
nie_average: transition
num_minibatches: 1
end_imitation: null          # the End term where the paper's code has it: 1.0 on ObjPlace (YesNoImitation), off on ObsNav
