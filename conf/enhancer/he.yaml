_target_: tae.enhancers.load_enhancer
name: he
weights: null
