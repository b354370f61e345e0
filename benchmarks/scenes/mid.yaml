# The paper's densities in a 6 um periodic cube (834 x 0.216 = 180 filaments, 2160 linkers), with the
# paper scenes' 16 elements per filament for equilibration and pulls: a stand-in for solver benchmarks.
name: mid
seed: 1
box: [6.0, 6.0, 6.0]
filaments: {count: 180, length: 4.0, elements: 4}
linkers: {count: 2160, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
equilibrate: {refine: 2}
