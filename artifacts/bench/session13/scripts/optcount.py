import sys, collections, onnxruntime as ort, onnx
o = ort.SessionOptions(); o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
o.optimized_model_filepath = '/tmp/s13/opt.onnx'; o.intra_op_num_threads = 1
ort.InferenceSession(sys.argv[1], o, providers=['CPUExecutionProvider'])
m = onnx.load('/tmp/s13/opt.onnx')
c = collections.Counter(n.op_type for n in m.graph.node)
print(len(m.graph.node), c.most_common(40))
