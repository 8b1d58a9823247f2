"""Evaluation: roll out any policy on a task, compute metrics, write a report folder."""

from avist_ma.eval.metrics import compute_metrics
from avist_ma.eval.policies import make_policy
from avist_ma.eval.report import evaluate, write_report
from avist_ma.eval.rollout import Trajectory, rollout

__all__ = ["Trajectory", "compute_metrics", "evaluate", "make_policy", "rollout", "write_report"]
