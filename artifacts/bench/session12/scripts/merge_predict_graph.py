"""Session 12 ad-hoc script, archived as it ran. Merge artifacts/baseline.onnx and artifacts/refiner.onnx into one graph (baseline modes -> refiner modes) at /tmp/s12/predict.onnx, for predict_parts.py"""
import onnx, onnx.compose
b=onnx.load('artifacts/baseline.onnx'); r=onnx.load('artifacts/refiner.onnx')
b=onnx.compose.add_prefix(b,'b/',rename_inputs=False,rename_outputs=False)
r=onnx.compose.add_prefix(r,'r/',rename_inputs=False,rename_outputs=False)
# graph-level: shared inputs keep their names; baseline's modes output feeds refiner's modes input
g=onnx.helper.make_graph(
    list(b.graph.node)+list(r.graph.node), 'predict',
    list(b.graph.input),
    list(b.graph.output)+list(r.graph.output),
    initializer=list(b.graph.initializer)+list(r.graph.initializer),
    value_info=list(b.graph.value_info)+list(r.graph.value_info))
m=onnx.helper.make_model(g,opset_imports=b.opset_import); m.ir_version=b.ir_version
onnx.checker.check_model(m)
onnx.save(m,'/tmp/s12/predict.onnx'); print(len(m.graph.node))
