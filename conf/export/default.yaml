# `tae export`: the trained TAE to ONNX (one graph per input size; batch axis optionally dynamic).
checkpoint: ${train.out_dir}/last.ckpt  # the trained TAE (model options from ${model})
output: ${train.out_dir}/tae.onnx  # the ONNX file written
height: 288                # input height of the graph (pixels)
width: 288                 # input width of the graph (pixels)
dynamic: false             # dynamic batch axis
opset: 17                  # ONNX opset version
check: true      # run onnxruntime on a random input and require max |ONNX - PyTorch| <= tolerance
tolerance: 1.0e-4          # largest |ONNX - PyTorch| accepted by check
