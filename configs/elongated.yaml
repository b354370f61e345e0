# The paper's elongated scene: a 25 x 6 x 6 um periodic box with one 20 um filament of 100
# elements along the long axis (through the box centre) among 4 um filaments at the paper's
# density: (900 um^3 * 3.336 um/um^3 - 20 um) / 4 um = 745 filaments, 9000 linkers.
name: elongated
seed: 2
# the paper's protocol (:286-299): 1 s of damped relaxation at kT = 0, then the force ramped to
# 100 pN in 1 s with viscous drag at dt = 0.01 s, every time step recorded; `protocol:
# quasi-static` switches to the static equilibrium and load continuation (the slow-loading limit)
protocol: paper
box: [25.0, 6.0, 6.0]
filaments: {count: 745, length: 4.0, elements: 4}
central_filament: {length: 20.0, elements: 100, axis: [1, 0, 0]}
linkers: {count: 9000, free_binding: sphere}  # as configs/paper.yaml (issue 3: the shell rule gives 57 % fewer crosslinks)
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
# the network is equilibrated (and pulled) with every element halved twice (0.25 um for the 4 um
# filaments; the 0.55 um mean segment between crosslinks spans two elements): the assembly's 1 um
# elements fold under load and give spurious limit points, and their low-force compliance is 23 %
# low.  At paper scale (realization 0): u.f at 0.5 pN within 3.6 % of its element-converged limit
# (8 elements: -15.5 %), and the -n1 pull 349 s without refinement rounds (8 elements: 2440 s with
# one); the equilibration from the assembled state 322 CPU-s (docs/benchmarks_pull.md)
equilibrate: {refine: 2}
campaign: {realizations: 10}
# tension decay: a tensile tangential force at an end of the central filament (filament 0): at
# s = 20 um along +t, and at s = 0 along -t; two pulls per network, 20 from 10 networks (paper :792)
pull: {filament: 0, s: end, directions: ["+t", "-t@start"]}
