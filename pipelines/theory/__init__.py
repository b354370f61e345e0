"""netforce theory: the analytic models of the paper (Grill et al., "Directed force propagation in
semiflexible networks", Soft Matter 2021; docs/model.md), computed, plus an exact sparse solve of the
spring network they approximate.

Modules
-------
self_consistent  self-consistent linear response k_par(k_s) of a central filament (paper l. 862-1037)
accordion        transfer matrix M(theta, alpha), tension fractions, log-normal law (l. 1039-1201)
branching        single-scattering angular tension distribution T_R(theta) (l. 1210-1274)
prediction       decay length xi = l_c/alpha from material or pull data vs simulation (l. 1336-1352)
spring_network   exact sparse solve of the linear spring network ("beyond the paper")
figures          all figures (``netforce theory figures -o DIR``)

Units: lengths um, forces pN, spring constants pN/um, bending rigidity pN um^2.  The
self-consistent model is dimensionless (spring constants in units of k_perp).
"""
