# The mid scene refined near the load point (benchmarks/scenes/mid_local.yaml, radii 2, 1, 0.5 um)
# with the hard-level settings that were the default before docs/benchmarks.md section 17
# (numerics.pull: relax_after_cuts 4, every relaxation step converged to the end tolerance),
# against mid_local under today's defaults.
#   netforce campaign benchmarks/scenes/mid_previous.yaml -o runs/mid_previous -j 1
name: mid-refine  # the name of mid_refine.yaml: the assembly stage key is shared
seed: 1
box: [6.0, 6.0, 6.0]
filaments: {count: 180, length: 4.0, elements: 4}
linkers: {count: 2160, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
equilibrate: {refine: 0}
pull: {refine_near: [2.0, 1.0, 0.5]}
numerics:
  pull: {relax_after_cuts: 4, relax_step_rtol: null}
campaign: {realizations: 2}
