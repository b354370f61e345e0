# The base scene of the numerical stress envelope (benchmarks/bench_stress_envelope.py): configs/tiny.yaml
# (the paper's filament and linker densities in a 3 um periodic cube, 0.8 s of assembly) pulled along
# +n1 through 1..100 pN.  The benchmark varies one parameter at a time from here.
name: envelope_base
seed: 7
box: [3.0, 3.0, 3.0]
filaments: {count: 23, length: 4.0, elements: 4}
linkers: {count: 270, free_binding: sphere}
assemble: {time: 0.8, dt: 0.01, checkpoint_every: 10}
pull: {directions: [+n1], levels: [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]}
