"""What the paper reports, in one place: the numbers every swarmjax study is measured against.

Sections of ``talent-codesign-swarm.tex``: 5.B (training), 5.C (MDPSO), 5.D (the fixed design and
the test bank), 5.E (cost and the nested estimate).
"""

from __future__ import annotations

#: Stage times of the paper's study (section 5.E), seconds: NSGA-II 6.7 min plus the Pareto model's
#: 3.5 s, co-design training 160 h, MDPSO 110.8 s; 160.1 h in all.
STAGE_SECONDS = {
    "pareto": 6.7 * 60 + 3.5,
    "train_codesign": 160 * 3600.0,
    "finalize": 110.8,
    "total": 160.1 * 3600.0,
}
#: Test success on the 40 handcrafted scenarios, 250 episodes per policy (section 5.D).
SUCCESS = {"codesign": 0.82, "fixed": 0.61}
#: How the paper's learned talents differ from the fixed design's (section 5.B: "higher range, lower
#: speed, and lower search speed"; the fixed design trades range for both speeds, section 5.D).
LEARNED_TALENT_DIRECTION = {"range_m": +1, "cruise_speed_mps": -1, "search_speed": -1}
#: Measured cost of one training episode (20 PyBullet environments, SB3), seconds.
SECONDS_PER_EPISODE = 10.47
#: The co-design study, hours (section 5.E).
CODESIGN_HOURS = STAGE_SECONDS["total"] / 3600.0
#: Decisions (PPO steps) of the co-design training, and the episodes they made (section 5.B).
CODESIGN_STEPS, CODESIGN_EPISODES = 3_000_000, 55_000
#: The estimate of one nested NSGA-II run (section 5.E), hours, and the protocol behind it.
NESTED_HOURS = 2333.0
NESTED_PROTOCOL = {"population": 120, "generations": 40, "episodes_per_design": 20_000}
