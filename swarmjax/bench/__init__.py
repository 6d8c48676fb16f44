"""Benchmarks that ship with the package (``swarmjax bench NAME``).

Each benchmark module exposes ``add_arguments(parser)`` and ``run(args) -> dict``; the returned
dict is what ``--json`` prints, and always carries ``device`` (see :func:`common.device_info`).
A benchmark measures swarmjax against a baseline run in the same process and reports the ratio.
"""

BENCHMARKS = ("env", "train", "nsga2", "mdpso")
