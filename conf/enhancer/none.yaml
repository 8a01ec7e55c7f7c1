_target_: tae.enhancers.load_enhancer
name: none
weights: null
