# The value-map camera pointer (avist_ma/agents/value_map.py, value_map_trainer.py): a small fully convolutional
# net gives every pixel of the camera panorama the rate at which pointing there sees new reachable surface, fit by
# regression to the pointings of uniform random pointing, then of its own fits. It needs the look inspector over
# the panorama (experiment=inspector_value_map sets it up).
name: value_map
n_envs: 12               # episodes per training target in each round (one batch of envs per target)
agent_steps: 230400      # decisions to collect: 2 rounds of 12 episodes x 4 targets x 4 agents x 600 decisions
wall_seconds: null       # wall-clock budget, s (checked after each batch; train stops at whichever comes first)
device: auto             # where the fits run: auto (CUDA where torch sees a GPU, else the CPU) | cpu | cuda | cuda:N
explore: 0.2             # rounds after the first: probability of a uniform pointing instead of the best pixel
eval_explore: 0.0        # the trained policy's (avist-ma eval, the report): 0 points at the best pixel always
epochs: 30               # Adam epochs of each fit (a fresh net after every round, on every sample so far)
hold_offset: 5.0         # s added to each hold's length in its rate: a one-decision hold rates near zero
discount: 0.0            # per second; above 0 fits each pointing's return by fitted Q-iteration, not its rate
sweeps: 3                # with discount: fitted Q-iteration sweeps ...
sweep_epochs: 10         # ... of this many epochs each
width: 32                # channels of the net's two convolutions
learning_rate: 1.0e-3
batch_size: 128          # pointings per Adam step
