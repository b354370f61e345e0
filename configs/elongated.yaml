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
# the network is equilibrated (and pulled) with every element halved once and a node at every
# crosslink attachment point, as configs/paper.yaml says why (docs/benchmarks.md section 24).
# Realization 0 against every element halved twice without crosslink nodes: xi 1-2 % longer and
# k_low 2-3 % lower; the damped equilibration 429 against 502 CPU-s, the two ramps 336 against
# 477, the two quasi-static pulls 354 against 310.
equilibrate: {refine: 1, crosslink_nodes: true}
campaign: {realizations: 10}
# tension decay: a tensile tangential force at an end of the central filament (filament 0): at
# s = 20 um along +t, and at s = 0 along -t; two pulls per network, 20 from 10 networks (paper :792)
pull: {filament: 0, s: end, directions: ["+t", "-t@start"]}
