# The mid scene (180 filaments in a 6 um cube, the paper's densities) at the paper scenes'
# discretization and protocol: crosslink nodes after one halving, filaments within 2 um of the load
# point halved once more, the damped equilibration and the viscous ramp.  A stand-in for the
# ramp's solver benchmarks (docs/benchmarks.md section 30).
name: mid
seed: 1
box: [6.0, 6.0, 6.0]
filaments: {count: 180, length: 4.0, elements: 4}
linkers: {count: 2160, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
equilibrate: {refine: 1, crosslink_nodes: true}
pull: {refine_near: [2.0]}
protocol: paper
