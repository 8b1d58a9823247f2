# TD3 from skrl (skrl.agents.torch.td3): one actor and twin critics shared by every agent, on the
# fixed rows (envs x agents) that Dreamer also learns from (avist_ma/envs/adapters/rows.py). The RL-AVIST
# paper's settings (its experiments section): batch 512, buffer 5M, gamma 0.997, lr 3e-4, learning
# starts 50k, exploration noise 0.1, tau 0.005, [384, 384], 150M steps. Sized here for a 2-core CPU
# and 1M agent-steps: a 1M buffer, [256, 256], gamma 0.99 and PPO's reward scale and curriculum
# (a learner that meets full-speed random-walk goals from the start learns to fire nothing).
name: td3
n_envs: 16                 # envs of the batched core (x n_agents rows, one replay stream each)
agent_steps: 1000000       # agent-steps to collect (train stops at whichever of these comes first)
wall_seconds: null         # wall-clock budget, s
device: auto               # auto (CUDA where torch sees a GPU, else the CPU) | cpu | cuda | cuda:N; the env stays on the CPU
save_every: 100000         # agent-steps between checkpoint.pt rewrites (with the replay) and model_<agent_steps>.pt snapshots (without)
log_every: 20000           # agent-steps between history / TensorBoard rows
reward_scale: 0.01         # the learner sees reward x this (the env's reward terms stay as documented)
curriculum_steps: 8000000  # goal speeds and spawn attitude spread ramp from 0 to the task's over this many agent-steps (0 = off), as PPO's
save_replay: true          # false: smaller checkpoints, resume not exact (the replay refills)
replay_capacity: 1000000   # transitions (agent-steps) kept
random_steps: 0            # agent-steps of uniform random actions first (uniform thrust tumbles a CubeSat; the exploration noise suffices)
learning_starts: 10000     # agent-steps collected before the first update
updates_per_step: 8        # gradient steps after each env step (= n_envs x n_agents agent-steps): the replay ratio
batch_size: 512
discount: 0.99
polyak: 0.005              # target networks' soft-update rate (tau)
actor_lr: 3.0e-4
critic_lr: 3.0e-4
policy_delay: 2            # critic updates per actor and target update
exploration_std: 0.1       # Gaussian action noise while collecting
smoothing_std: 0.2         # target policy smoothing noise ...
smoothing_clip: 0.5        # ... clipped to this
grad_norm_clip: 0.0        # 0: no clipping
hidden_dims: [256, 256]    # actor and critics
activation: relu
obs_normalization: true    # skrl's running standard scaler on observations
