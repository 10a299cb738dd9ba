"""Session 12 ad-hoc script, archived as it ran. Two baseline ONNX files in blocks (tools.bench.compare_graphs) at 1-64 agents. Usage: ... compare_baselines.py NEW.onnx OLD.onnx ITERS"""
import sys, json, warnings; warnings.filterwarnings('ignore')
sys.path.insert(0,'.')
from tools.client_cli import load_scenes
from tools.bench import refiner_feeds, resize_agents, session, compare_graphs
scenes=load_scenes('/tmp/val_root','DR_USA_Roundabout_FT/vehicle_tracks_008',8,'.cache/scenes')
f0=refiner_feeds(scenes,'artifacts')[0]
new,old=session(sys.argv[1]),session(sys.argv[2])
for n in (1,8,10,16,32,64):
    r=compare_graphs(new,old,resize_agents(f0,n),int(sys.argv[3]))
    print(json.dumps({k:round(v,3) if isinstance(v,float) else v for k,v in r.items()}))
