# The mid scene of benchmarks/scenes/mid_refine.yaml equilibrated at the assembly's discretization
# (4 elements per filament) and refined near the load point only (pull.refine_near: a filament
# within r_k of the load point halved once per radius), for docs/benchmarks.md "Discretization:
# run time against error" (the reference: mid_refine.yaml, equilibrate.refine: 3).
#   netforce campaign benchmarks/scenes/mid_local.yaml -o runs/mid_local -j 1
name: mid-refine  # the name of mid_refine.yaml: the assembly stage key is shared
seed: 1
box: [6.0, 6.0, 6.0]
filaments: {count: 180, length: 4.0, elements: 4}
linkers: {count: 2160, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
equilibrate: {refine: 0}
campaign: {realizations: 2}
sweep:
  grid:
    pull.refine_near: [[2.0, 1.0, 0.5], [3.0, 1.5, 0.75]]
