# A smoke-test box: the paper's filament density (3.34 um of filament per um^3) and linker density
# (10 per um^3) in a 3 um periodic cube, with the paper scene's binding rule (free_binding: sphere,
# configs/paper.yaml).  0.8 s of assembly forms 52-60 crosslinks that join all 23 filaments into one
# network (realizations 0-3; tests/test_robust_tiny.py); every stage runs in seconds.
name: tiny
seed: 7
box: [3.0, 3.0, 3.0]
filaments: {count: 23, length: 4.0, elements: 4}
linkers: {count: 270, free_binding: sphere}
assemble: {time: 0.8, dt: 0.01, checkpoint_every: 10}
