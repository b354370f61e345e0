"""``netforce analyze`` and ``netforce render``: every simulation result of the paper from a campaign.

Modules (each analysis is a plain function usable from Python; ``docs/analysis.md`` says what every
number means):

* ``loading``       read a campaign directory (``rNNN/pull_<direction>.h5``) into ``Pull`` records
* ``stiffness``     force-displacement curves, effective spring constants (Fig. 2)
* ``continuum``     displacement field against the isotropic point-force solution (Fig. 4)
* ``axial``         axial force at element centres: distributions and moments (Fig. 5)
* ``chains``        force chains: energy thresholds, length fractions, power laws, loaded crosslinks (Fig. 6)
* ``decay``         tension decay along the loaded (central) filament, decay lengths (Fig. 7)
* ``network_stats`` crosslink counts, segment lengths, connectivity
* ``render``        3D pictures (pyvista, off-screen) and ``.vtp`` files for ParaView
* ``figures``       the matplotlib figures
* ``summary``       ``analyze(DIR)``: ``summary.json`` and every figure
* ``sweep_table``   a sweep (``sweep.json``): one table of every point's quantities, one figure per quantity
"""
