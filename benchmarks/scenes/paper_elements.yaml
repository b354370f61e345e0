# Override for the paper's own discretization (issue: validation at the paper's elements):
# the assembly's 4 elements per 4 um filament, crosslinks attached inside elements (no nodes
# at the attachment points), no refinement near the load and no adaptive refinement rounds.
# Use with `netforce equilibrate RUN -c` and `netforce pull RUN -c`.
equilibrate: {refine: 0, crosslink_nodes: false}
pull: {refine_near: [], prerefine: 0}
numerics:
  pull: {tol_res: 1.0e-8, relax_after_cuts: 1, refine_rounds: 0}
