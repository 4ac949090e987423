"""The IM -> FM study's core, at the standard budget: the paper's learner on layout 0, 3 training seeds.

    python docs/results/imfm/run_core.py OUT [--workers N]

The standard preset's full study (``lere reproduce --preset standard --only imfm``: both learners, 3 layouts,
every training choice; ~10 h of one core) did not fit the compute of the session that committed these results.
This runs its first jobs, which every comparison needs: the paper's MADDPG IM- and FM-trained with displacement
actions, carrying every test-time choice (N_f, speed cap, initial speeds, controller profile, the observation
shift), and the same learner IM- and FM-trained with absolute targets in Q (the paper's reading). The jobs are
the full study's own (same configuration, seeds and tests, keyed by content), so a later full run under the same
OUT/jobs reuses them.
"""
import argparse
import dataclasses

from lere.experiments.presets import get_preset
from lere.experiments.reproduce import reproduce


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="output directory (resumable: a rerun skips finished jobs)")
    parser.add_argument("--workers", type=int, default=1, help="parallel training jobs (default 1)")
    args = parser.parse_args()

    standard = get_preset("standard")
    core = dataclasses.replace(standard.imfm, layouts=(0,), learners=("paper",),
                               training_choices=("absolute target in Q",), long_factor=None)
    reproduce(dataclasses.replace(standard, name="standard-imfm-core", imfm=core), out=args.out, only=["imfm"],
              workers=args.workers, progress=False)


if __name__ == "__main__":  # the job workers are spawned and import this file
    main()
