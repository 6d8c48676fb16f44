"""The paper's case study (section 5) at the paper's scale, set beside the paper's numbers.

``swarmjax codesign --preset paper`` with one device per training by default: the paper's
network, 3M decisions per training seed, the paper's 30 training scenarios, the 5 km fixed
design, MDPSO, the 40-scenario test bank. It prints the report's "Against the paper" table: test
success of both designs, which way the learned talents moved, the training cost per episode and
per decision, and the whole study's time. Everything lands in ``OUT`` (``report.md``,
``report.json``'s ``against_paper``, the figures); re-running with the same ``OUT`` reuses the
finished stages, so a killed run resumes. Every other ``swarmjax codesign`` option passes through.

    python experiments/paper_reproduction.py --seeds 1 --out runs/paper1   # hours on a 2-core CPU
    python experiments/paper_reproduction.py --out runs/paper3             # 3 seeds (docs/results.md: times)
"""

from __future__ import annotations

import sys

from swarmjax.cli import main

# On a 2-core CPU the paper's network trains faster on one host device than on two
# (``swarmjax bench train --preset paper --devices N`` compares them); on an accelerator, 1 is the
# one GPU. A --devices given here wins (it comes later); --preset comes last, so this script always
# runs the paper's.
DEFAULTS = ("--devices", "1")

if __name__ == "__main__":
    raise SystemExit(main(["codesign", *DEFAULTS, *sys.argv[1:], "--preset", "paper"]))
