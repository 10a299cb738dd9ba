"""Session 17 ad-hoc script, archived as it ran: where the shipped refiner's time goes, by timing prefixes of its
graph. Each prefix (onnx.utils.Extractor: everything the named tensors need, from the model's inputs) is timed in
blocks of RUNS runs, all prefixes and the whole graph taking turns for ROUNDS rounds (one-thread onnxruntime, the
bench scene tiled to 10 agents); a prefix's time includes everything upstream of its tensors.
Usage (repo root): .venv/bin/python artifacts/bench/session17/scripts/subgraph_times.py artifacts/refiner.onnx"""
import os, sys, time, tempfile
import numpy as np, onnx
from onnx import shape_inference
from onnx.utils import Extractor
sys.path.insert(0, ".")
from tools.bench import refiner_feeds, resize_agents, session
from tools.client_cli import load_scenes

CUTS = {  # tensor names of the session-17 export (0.10.1)
    "context (history, neighbours, 16 lanes per agent)": ["/model/context/lanes/Add_1_output_0"],
    "trajectory features (Fourier + encoder)": ["/model/traj_enc.3/Gemm_output_0"],
    "F0 (both, fused)": ["/model/fuse/Reshape_output_0"],
    "T-T topology + edge MLP (to its folded last layer)": ["/model/tt_phi.5/Relu_output_0"],
    "T-L lane pre-selection (top-4 per mode)": ["/model/TopK_output_1"],
    "T-L + closest-step search": ["/model/ArgMin_1_output_0"],
    "T-L keys (topology, lane encoder, lambda, phi)": ["/model/tl_phi/Reshape_output_0"],
    "F0 + both topologies": ["/model/fuse/Reshape_output_0", "/model/tt_phi.5/Relu_output_0", "/model/tl_phi/Reshape_output_0"],
    "F0 + T-T keys + T-T attention": ["/model/tt.0/Add_3_output_0"],
    "everything before the head (T-L attention output)": ["/model/tl.0/Add_1_output_0"],
}
path = sys.argv[1]
rounds, runs = int(os.environ.get("ROUNDS", 40)), int(os.environ.get("RUNS", 20))
m = onnx.load(path)
ext = Extractor(shape_inference.infer_shapes(m))
inputs = [i.name for i in m.graph.input]
tmp = tempfile.mkdtemp()
files = {"whole graph": path}
for name, outs in CUTS.items():
    f = os.path.join(tmp, f"{len(files)}.onnx")
    onnx.save(ext.extract_model(inputs, outs), f)
    files[name] = f
scenes = load_scenes("/tmp/val_root", "DR_USA_Roundabout_FT/vehicle_tracks_008", 8, ".cache/scenes")
feed = resize_agents(refiner_feeds(scenes, "artifacts")[0], 10)
sess = {}
for name, f in files.items():
    s = session(f)
    sess[name] = (s, {i.name: feed[i.name] for i in s.get_inputs()}, len(onnx.load(f).graph.node))
res = {name: [] for name in files}
for _ in range(rounds):
    for name, (s, fd, _) in sess.items():
        for _ in range(5):
            s.run(None, fd)
        t = []
        for _ in range(runs):
            a = time.perf_counter(); s.run(None, fd); t.append(time.perf_counter() - a)
        res[name].append(np.median(t) * 1e3)
whole = np.array(res["whole graph"])
print(f"{path}, 10 agents, {rounds} rounds x {runs} runs; median of the rounds' p50 (ms), share of the whole graph's")
for name, (_, _, nodes) in sess.items():
    r = np.array(res[name])
    print(f"{np.median(r):6.3f} ms  {np.median(r / whole):5.2f}  {nodes:4d} nodes  {name}")
