"""``swarmjax pareto --out DIR``: the talent Pareto model by the paper's protocol (step b)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from swarmjax.errors import SwarmjaxError
from swarmjax.io import dumps


def register(sub) -> None:
    p = sub.add_parser("pareto", help="NSGA-II on the quadcopter model, then the Pareto model and decoder")
    p.add_argument("--out", required=True, help="directory for pareto.npz, front.csv and the figures")
    p.add_argument("--runs", type=int, default=6, help="independent NSGA-II runs (default 6)")
    p.add_argument("--pop", type=int, default=120, help="population size (default 120)")
    p.add_argument("--gens", type=int, default=40, help="generations (default 40)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--no-figures", action="store_true", help="skip pareto.png and talent_space.png")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if min(args.runs, args.gens) < 1 or args.pop < 10:
        raise SwarmjaxError(f"need --runs >= 1, --gens >= 1 and --pop >= 10, got {args.runs}, {args.gens}, {args.pop}")
    import jax
    import numpy as np

    from swarmjax.design import pareto, quadcopter
    from swarmjax.figures import save_png
    from swarmjax.io import write_text

    out = Path(args.out)
    t0 = time.perf_counter()
    protocol = pareto.run_protocol(jax.random.PRNGKey(args.seed), args.runs, args.pop, args.gens)
    t_protocol = time.perf_counter() - t0
    facts = pareto.protocol_facts(protocol, seed=args.seed, runs=args.runs, pop=args.pop, gens=args.gens)
    facts["timings_s"] = {"protocol": round(t_protocol, 3)}
    pareto.save_pareto(out / "pareto.npz", protocol.model, facts)
    header = ",".join(("search_speed", "cruise_speed_mps", "range_m") + quadcopter.VARIABLES)
    rows = np.concatenate([protocol.talents, protocol.designs], axis=1)
    write_text(out / "front.csv", header + "\n" + "\n".join(",".join(f"{v:.6g}" for v in row) for row in rows) + "\n")
    figures = []
    if not args.no_figures:
        save_png(pareto.plot_pareto(protocol.model, protocol.talents), out / "pareto.png", dpi=120)
        save_png(pareto.plot_talent_space(front_talents=protocol.talents), out / "talent_space.png", dpi=110)
        figures = [str(out / "pareto.png"), str(out / "talent_space.png")]
    facts["timings_s"]["total"] = round(time.perf_counter() - t0, 3)
    facts["files"] = [str(out / "pareto.npz"), str(out / "front.csv"), *figures]
    if args.json:
        sys.stdout.write(dumps(facts, indent=2) + "\n")
        return 0
    d, lo, hi = facts["diagnostics"], facts["talent_bounds"]["lo"], facts["talent_bounds"]["hi"]
    print(f"NSGA-II {args.runs} runs x pop {args.pop} x {args.gens} gens on f_M: {t_protocol:.2f} s "
          f"(compilation included); {d['n_points']} non-dominated talent triples")
    print(f"range surrogate: degree {d['range_degree']} (cross-validated), RMSE {d['range_rmse_m']:.0f} m, "
          f"R^2 {d['range_r2']:.3f}")
    print(f"cruise band Q05-Q95 covers {100 * d['quantile_coverage']:.1f} % of the front (nominal 90 %)")
    print(f"talent bounds: search {lo[0]:.3f}-{hi[0]:.3f}, cruise {lo[1]:.1f}-{hi[1]:.1f} m/s, "
          f"range {lo[2] / 1000:.2f}-{hi[2] / 1000:.2f} km")
    print("wrote " + ", ".join(facts["files"]) + f" in {facts['timings_s']['total']:.1f} s")
    return 0
