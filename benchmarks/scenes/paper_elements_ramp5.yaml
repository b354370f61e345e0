# Override for the paper protocol's first data points at the paper's own discretization: the
# ramp at the paper's rate (100 pN/s: 5 pN in 0.05 s at dt = 0.01 s) to 5 pN only, which is the
# first 5 steps of the full ramp to 100 pN in 1 s (an implicit Euler step depends only on the
# steps before it), on the elements of paper_elements.yaml (4 per filament, crosslinks inside
# elements).  k_low comes from the 1 and 2 pN steps.  Use with `netforce pull RUN -c ... --mode
# dynamic` on a network equilibrated with paper_elements.yaml and --method damped.
pull: {levels: [1.0, 2.0, 3.0, 4.0, 5.0], ramp_time: 0.05, refine_near: [], prerefine: 0}
numerics:
  pull: {tol_res: 1.0e-8, relax_after_cuts: 1, refine_rounds: 0}
