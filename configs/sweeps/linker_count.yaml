# Linker density sweep on the quick scene (pipelines/campaign.py QUICK_SCENE: the paper's filament
# density and protocol in a 4 um periodic box): 4 linker counts x 2 realizations.  The pulls and
# equilibrations differ per point; the four points share nothing else.
#   netforce sweep configs/sweeps/linker_count.yaml -o runs/linker_count     (what will run)
#   netforce campaign configs/sweeps/linker_count.yaml -o runs/linker_count
#   netforce analyze runs/linker_count                                       (sweep_table.csv, figures)
name: quick-linker-count
seed: 11
box: [4.0, 4.0, 4.0]
filaments: {count: 53, length: 4.0, elements: 4}
linkers: {count: 640, free_binding: sphere}
assemble: {time: 1.5, dt: 0.01, checkpoint_every: 10}
campaign: {realizations: 2}
sweep:
  grid:
    linkers.count: [320, 640, 960, 1280]
