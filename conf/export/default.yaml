# `tae export`: the trained TAE to ONNX (one graph per input size; batch axis optionally dynamic).
checkpoint: ${train.out_dir}/best.ckpt
output: ${train.out_dir}/tae.onnx
height: 288
width: 288
dynamic: false
opset: 17
check: true      # run onnxruntime on a random input and require max |ONNX - PyTorch| <= tolerance
tolerance: 1.0e-4
