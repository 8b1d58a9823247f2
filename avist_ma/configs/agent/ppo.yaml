# PPO (rsl-rl-lib) shared by every agent: rows = envs x agents. The baseline every learned
# comparison runs against (benchmarks/learn_track.py); change it only with a note.
# From the reference hyperparameters (lr 1e-4, clip 0.1, 16 epochs, gamma 0.997, lambda 0.9,
# [384, 384]), sized for a 2-core CPU: fewer epochs and smaller networks; rewards scaled so
# returns suit the value function; a fixed learning rate (rsl-rl's adaptive schedule drives it
# to its floor on this task); a small initial action noise (large noise swamps a CubeSat's
# ~0.14 m/s^2 thrust authority). The curriculum starts on still goals and aligned spawns: on
# full-speed random-walk goals from the start, the goals outrun a policy that has not yet
# learned to fire, and it settles on zero thrust.
name: ppo
n_envs: 64                 # envs of the rsl-rl adapter (x n_agents rows)
iterations: 1000           # learning iterations (train stops at whichever of these comes first)
agent_steps: null          # agent-steps instead of iterations (rounded up to whole iterations); null: iterations count
wall_seconds: null         # wall-clock budget, s
device: auto               # auto (CUDA where torch sees a GPU, else the CPU) | cpu | cuda | cuda:N; the env stays on the CPU
distributed: false         # rsl-rl's multi-GPU PPO: launch with torchrun --nproc_per_node N (one env batch and GPU per rank)
num_steps_per_env: 32
save_interval: 50          # iterations between checkpoints (model_<iterations>.pt); checkpoint.pt at the end
reward_scale: 0.01         # the learner sees reward x this (the env's reward terms stay as documented)
# choices_only: true      # (unset: false) the actor's loss counts only the rows whose action chooses: with
#                          # env.inspector.action=look or viewpoint (agents/choice_advantages.py)
# teacher:                 # (unset: none) the actor starts as a clone of a trained value map (agents/pointer_cloning.py)
#   checkpoint: RUN/checkpoint.pt  # a value map's (avist-ma train agent=value_map)
#   decisions: 153600      # decisions the map flies PPO's envs; every pointing row is a label (they count as agent-steps)
#   explore: 0.2           # a uniform pointing flies instead of the best pixel this often (the label stays the best)
#   epochs: 30
#   learning_rate: 1.0e-3
#   batch_size: 128
#   critic_iterations: 0   # PPO's first this many iterations update the critic alone, the cloned actor held
curriculum_steps: 8000000  # goal speeds and spawn attitude spread ramp from 0 to the task's over this many agent-steps (0 = off)
algorithm:
  learning_rate: 1.0e-3
  schedule: fixed
  desired_kl: 0.01
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.005
  max_grad_norm: 1.0
actor:
  hidden_dims: [256, 256]
  activation: elu
  obs_normalization: true
  rnn_type: null           # gru | lstm: a recurrent core before the MLP head (memory across steps); null: none
  rnn_hidden_dim: 128
  rnn_num_layers: 1
  cells: null              # [16, 8]: actions drawn over a grid of cells of the action box, one logit a cell
                           # (agents/cell_distribution.py), not from the Gaussian below; null: the Gaussian
  spatial_head: false      # with cells and the panorama: the cells' logits also from a convolution over the image
                           # (agents/spatial_cnn.py), one logit a pixel, averaged over each cell's block
  distribution_cfg:
    class_name: GaussianDistribution
    init_std: 0.2
critic:
  hidden_dims: [256, 256]
  activation: elu
  obs_normalization: true
