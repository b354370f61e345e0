name: format0-fixture
seed: 7
box: [3.0, 3.0, 3.0]
filaments: {count: 23, length: 4.0, elements: 4}
linkers: {count: 270, free_binding: sphere}
assemble: {time: 0.3, dt: 0.01, checkpoint_every: 10}
pull: {levels: [1.0, 5.0], directions: [+t]}
