# DreamerV3 (2024+ revision, written here in PyTorch): one world model and one actor-critic
# shared by every agent; each agent's stream is its own sequence in replay. Defaults are the
# method's (Hafner et al., Nature 2025, and github.com/danijar/dreamerv3); any DreamerConfig field can be set here or as
# agent.<field>=... (see avist_ma/agents/dreamer/config.py).
name: dreamer
# trainer
n_envs: 16                 # envs of the batched core (x n_agents rows, one replay stream each)
agent_steps: 1000000       # agent-steps to collect (train stops at whichever of these comes first)
wall_seconds: null         # wall-clock budget, s
device: auto               # auto (CUDA where torch sees a GPU, else the CPU) | cpu | cuda | cuda:N; the env stays on the CPU
save_every: 100000         # agent-steps between checkpoint.pt rewrites (with the replay) and model_<agent_steps>.pt snapshots (without)
log_every: 50              # updates between TensorBoard rows
reward_scale: 1.0          # symlog two-hot heads need no reward scaling
save_replay: true          # false: smaller checkpoints, resume not exact (replay refills)
curriculum_steps: 0        # goal speeds and spawn attitude spread ramp from 0 to the task's over this many agent-steps (0 = off, the method; PPO's config uses 8M)
# model
size: 1m                   # 1m | 12m | 25m | 50m (deter, hidden, classes, units from the preset)
# learning
train_ratio: 32.0          # replayed steps per agent-step
action_repeat: 1           # control steps each action is held for (rewards summed); the train ratio stays per agent-step
batch_size: 16
batch_length: 64
imag_horizon: 15
imag_last: 0               # 0: imagine from every replayed step (the method); K: from the last K only (K x cheaper)
actor_grad: reinforce      # reinforce (the 2024+ method) | backprop (the 2023 method's continuous-action gradient, through the frozen world model)
lr: 4.0e-5
ac_lr: null                # actor and critic learning rate; null: lr (the 2024+ method; the 2023 one gave them 3e-5 against the model's 1e-4)
warmup: 1000
replay_capacity: 5000000
