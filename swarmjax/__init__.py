"""swarmjax: talent-based co-design of quadcopter bodies and swarm tactics, in pure JAX.

The pipeline (paper Fig. 2) flows one way through the subpackages:

* :mod:`swarmjax.maps` - real OpenStreetMap cities compiled to padded graph tensors;
* :mod:`swarmjax.scenario` - missions on a map and the three path classes (Floyd-Warshall in ``jit``);
* :mod:`swarmjax.env` - the SWARM-CAE mission simulator (Jumanji/gymnax-style API);
* :mod:`swarmjax.design` - quadcopter talent model, NSGA-II, Pareto model and decoder, MDPSO;
* :mod:`swarmjax.policy` and :mod:`swarmjax.train` - the talent-infused GCAPCN policy and PPO;
* :mod:`swarmjax.study` - the co-design study, its baseline, evaluation and report.
"""

__version__ = "0.1.0"
