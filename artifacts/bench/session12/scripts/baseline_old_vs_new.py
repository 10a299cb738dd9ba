"""Session 12 ad-hoc script, archived as it ran. Max |difference| between two baseline ONNX files on 120 real validation scenes in batches of 8. Usage: .venv/bin/python artifacts/bench/session12/scripts/baseline_old_vs_new.py OLD.onnx NEW.onnx (needs /tmp/val_root, the validation recordings)"""
import sys, warnings, numpy as np; warnings.filterwarnings('ignore'); sys.path.insert(0,'.')
from tools.client_cli import load_scenes
from tools.bench import session, _feed
from model.data.scene import collate
a,b=session(sys.argv[1]),session(sys.argv[2])
mx=0; n=0
for rec in ['DR_USA_Roundabout_FT/vehicle_tracks_008','DR_USA_Intersection_MA/vehicle_tracks_011']:
    sc=load_scenes('/tmp/val_root',rec,60,'.cache/scenes')
    for i in range(0,len(sc),8):
        f=collate(sc[i:i+8]).as_dict()
        ra=a.run(None,_feed(a,f)); rb=b.run(None,_feed(b,f))
        m=f['agent_mask'][:,:,None,None,None]
        mx=max(mx,float(np.abs((ra[0]-rb[0])*m).max()), float(np.abs(ra[1]-rb[1]).max())); n+=len(sc[i:i+8])
print('scenes',n,'max |old-new| over modes and logits',mx)
