import sys, warnings; warnings.filterwarnings('ignore')
from onnxruntime.quantization import quantize_dynamic, QuantType
from onnxruntime.quantization.shape_inference import quant_pre_process
src, out = sys.argv[1], sys.argv[2]
ops = sys.argv[3].split(',') if len(sys.argv) > 3 else ['MatMul', 'Gemm']
quant_pre_process(src, '/tmp/s13/pre.onnx', skip_symbolic_shape=True)
quantize_dynamic('/tmp/s13/pre.onnx', out, weight_type=QuantType.QInt8, op_types_to_quantize=ops, per_channel=True, extra_options={"MatMulConstBOnly": True})
print('ok', out)
