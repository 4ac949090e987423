"""The experiments of the paper's Section VIII (and Section IV's flight study), one module each,
and ``reproduce``, which runs them and writes the report."""

from lere.experiments.reproduce import EXPERIMENTS, reproduce

__all__ = ["EXPERIMENTS", "reproduce"]
