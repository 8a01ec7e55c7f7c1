_target_: tae.enhancers.load_enhancer
name: pairlie
weights: null  # weights/PairLIE.pth
exponent: 0.2
