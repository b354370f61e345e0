# The paper's cubic box (Grill et al., model.md section 1): 834 filaments of 4 um (4 HSR elements
# each) and 1e4 free linkers in a 10 um periodic cube, 1.5 s of assembly at dt = 0.01 s,
# T = 293 K, eta = 1e-3 Pa s; E = 1 GPa, nu = 0.3, A = 1.9e-7 um^2, I = 2.85e-11 um^4, Ip = 5.7e-11 um^4.
name: paper
seed: 1
# the paper's protocol (:286-299): 1 s of damped relaxation at kT = 0, then the force ramped to
# 100 pN in 1 s with viscous drag at dt = 0.01 s, every time step recorded; `protocol:
# quasi-static` switches to the static equilibrium and load continuation (the slow-loading limit)
protocol: paper
box: [10.0, 10.0, 10.0]
filaments: {count: 834, length: 4.0, elements: 4}
material: {E: 1.0e9, nu: 0.3}
section: {A: 1.9e-7, I: 2.85e-11, Ip: 5.7e-11}
fluid: {viscosity: 1.0e-3, temperature: 293.0}
# free_binding: sphere -- a free linker binds to a spot within (L + dL)/2 = 51 nm, not only in the
# 2 nm shell [49, 51] nm of 4C's rule: with the shell the first bond is rate-limiting and the count
# is 57 % below the paper's (1308 vs 2998-3097, docs/benchmarks.md, issue 3); with the ball it is
# within 10 % (docs/model_choices.md).  ``free_binding: shell`` restores 4C's rule.
linkers: {count: 10000, length: 0.1, tolerance: 0.002, k_on: 1.0e5, k_off: 0.0, spot_spacing: 0.1,
          free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
# the network is equilibrated (and pulled) with every element halved once and a node at every
# crosslink attachment point (about 13 elements per 4 um filament, 11143 in all): a crosslink
# passes a moment to its filament at a point, which the cubic centreline cannot carry inside an
# element.  On the mid networks, against the finest scheme measured (crosslink nodes after three
# halvings), u.f is within 3.8 % and k_low 2.1 %, where every element halved twice without
# crosslink nodes (13344 elements) is 7.6 % and 8.5 % off; at paper scale a Newton iteration costs
# the same for both (docs/benchmarks.md section 24).  The assembly's 1 um elements alone fold
# under load and give spurious limit points (section 10).
equilibrate: {refine: 1, crosslink_nodes: true}
# the filaments within 2 um of the load point halved once more (0.25 um elements between their
# crosslink nodes) for the pulls, once per network (RUN_DIR/refined_near.h5): at paper scale the
# +t and -t pulls of realization 0 then need no adaptive refinement round, whose failed first
# attempt cost three quarters of a pull (docs/benchmarks.md sections 21 and 24)
pull: {refine_near: [2.0]}
campaign: {realizations: 10}
