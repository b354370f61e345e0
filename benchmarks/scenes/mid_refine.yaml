# The mid scene (benchmarks/scenes/mid.yaml: the paper's densities in a 6 um periodic cube) with
# every filament discretized uniformly at 4 x 2^n elements, n = 0..3, for the accuracy reference of
# docs/benchmarks.md "Discretization: run time against error" (n = 3 is the reference).
#   netforce campaign benchmarks/scenes/mid_refine.yaml -o runs/mid_refine -j 1
name: mid-refine
seed: 1
box: [6.0, 6.0, 6.0]
filaments: {count: 180, length: 4.0, elements: 4}
linkers: {count: 2160, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
campaign: {realizations: 2}
sweep:
  grid:
    equilibrate.refine: [3, 2, 1, 0]
