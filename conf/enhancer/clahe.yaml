_target_: tae.enhancers.load_enhancer
name: clahe
weights: null
clip_limit: 2.0
tile_grid: 8
space: lab
