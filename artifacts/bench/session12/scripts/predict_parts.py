"""Session 12 ad-hoc script, archived as it ran. Predict = baseline then refiner: each alone, run twice in a row, alternating, and one merged graph (/tmp/s12/predict.onnx from merge_predict_graph.py). Usage: ... predict_parts.py"""
import sys, time, warnings, numpy as np; warnings.filterwarnings('ignore'); sys.path.insert(0,'.')
from tools.client_cli import load_scenes
from tools.bench import refiner_feeds, resize_agents, session, _feed, _timeit
scenes=load_scenes('/tmp/val_root','DR_USA_Roundabout_FT/vehicle_tracks_008',8,'.cache/scenes')
f=resize_agents(refiner_feeds(scenes,'artifacts')[0],10)
b=session('artifacts/baseline.onnx'); r=session('artifacts/refiner.onnx')
bf=_feed(b,f); modes=b.run(None,bf)[0]; rf=_feed(r,{**f,'modes':modes})
def pred():
    m=b.run(None,bf)[0]; r.run(None,_feed(r,{**f,'modes':m}))
for rep in range(3):
    tb=_timeit(lambda: b.run(None,bf),200)['p50_ms']; tr=_timeit(lambda: r.run(None,rf),200)['p50_ms']; tp=_timeit(pred,200)['p50_ms']
    print('baseline %.2f refiner %.2f sum %.2f predict %.2f'%(tb,tr,tb+tr,tp))
def alt(): b.run(None,bf); r.run(None,rf)
def ref2(): r.run(None,rf); r.run(None,rf)
def base2(): b.run(None,bf); b.run(None,bf)
for rep in range(2):
    print('alternating fixed inputs %.2f  refiner x2 %.2f  baseline x2 %.2f'%(_timeit(alt,200)['p50_ms'],_timeit(ref2,200)['p50_ms'],_timeit(base2,200)['p50_ms']))
p=session('/tmp/s12/predict.onnx'); pf=_feed(p,f)
o=p.run(None,pf); ref=r.run(None,_feed(r,{**f,'modes':b.run(None,bf)[0]}))[0]
print('merged max diff', float(np.abs(o[2]-ref).max()), float(np.abs(o[0]-b.run(None,bf)[0]).max()))
for rep in range(3):
    print('merged %.2f  two sessions %.2f'%(_timeit(lambda: p.run(None,pf),200)['p50_ms'], _timeit(pred,200)['p50_ms']))
