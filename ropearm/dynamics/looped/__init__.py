"""Looped code generation: the model's functions as kernels called in loops.

* :mod:`.packing`: named rows of the kernels' packed arguments;
* :mod:`.chain_kernels`, :mod:`.rope_kernels`: SX kernels of one joint, one rope division,
  one scan step, one rope;
* :mod:`.indexing`: the integer index arrays and sparse constants of a topology;
* :mod:`.segments`: sums over consecutive column segments (per rope, per joint);
* :mod:`.derived`: ``ropearm_derived(p) -> d`` with loops;
* :mod:`.ropes`: the rope network; :mod:`.model`: :class:`~.model.LoopedModel`, the whole
  graph of every variant and formulation.
"""
