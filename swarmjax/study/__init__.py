"""Studies on top of the simulator and the policies: evaluation (and, later, the co-design runs)."""

from swarmjax.study.evaluate import evaluate

__all__ = ["evaluate"]
