"""Policies: the classical baseline controller, PPO (rsl-rl-lib) and DreamerV3."""
