# The built-in quick scene of `netforce campaign` (the paper's filament and linker densities in a
# 4 um periodic cube) with the paper scenes' 16 elements per filament for equilibration and pulls.
name: quick16
seed: 11
box: [4.0, 4.0, 4.0]
filaments: {count: 53, length: 4.0, elements: 4}
linkers: {count: 640, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
equilibrate: {refine: 2}
