"""The design layer: steps a, b and d of the co-design pipeline (paper Fig. 2; SPEC section 4).

* :mod:`~swarmjax.design.quadcopter` - f_M, morphology to talents and constraints;
* :mod:`~swarmjax.design.nsga2` - jitted NSGA-II (``minimize``, or ``init/ask/tell``);
* :mod:`~swarmjax.design.hypervolume` - exact 2-D and 3-D hypervolume;
* :mod:`~swarmjax.design.pareto` - the paper protocol, Pareto model and talent decoder;
* :mod:`~swarmjax.design.mdpso` - mixed-discrete PSO and morphology finalisation;
* :mod:`~swarmjax.design.problems` - ZDT1, ZDT2, DTLZ2 and BNH for tests and benchmarks.

The submodules are imported on use, so importing one does not pull in the others.
"""
