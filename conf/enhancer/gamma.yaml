_target_: tae.enhancers.load_enhancer
name: gamma
weights: null
gamma: 0.5
