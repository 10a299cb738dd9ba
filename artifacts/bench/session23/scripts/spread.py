import numpy as np, sys
sys.path.insert(0,'/work/main')
from model.metrics import final_speed, miss_threshold
d=np.load(sys.argv[1]); gt=d['gt']; B=d['baseline']; R=d['refined']; sc=d['agent_scene']
def spread(P):
    e=P[:,:,-1]; dd=np.linalg.norm(e[:,:,None]-e[:,None],axis=-1); K=e.shape[1]
    return dd.sum((1,2))/(K*(K-1))
sb, sr = spread(B), spread(R)
print('endpoint spread mean: base %.4f refined %.4f ratio %.4f'%(sb.mean(), sr.mean(), sr.mean()/sb.mean()))
# heading from gt final displacement
v = gt[:,-1]-gt[:,-2]; h=np.arctan2(v[:,1],v[:,0])
spd = final_speed(gt)
tau = miss_threshold(spd)
def misses(P):
    err=P[:,:,-1]-gt[:,None,-1]
    c,s=np.cos(h)[:,None],np.sin(h)[:,None]
    lon=err[...,0]*c+err[...,1]*s; lat=-err[...,0]*s+err[...,1]*c
    return (np.abs(lat)>1.0)|(np.abs(lon)>tau[:,None]), lon, lat
mb,lonb,latb=misses(B); mr,lonr,latr=misses(R)
# scene-level min over k of miss fraction
scenes=np.unique(sc, return_inverse=True)[1]; S=scenes.max()+1
def scene_mr(m):
    cnt=np.bincount(scenes,minlength=S)
    frac=np.stack([np.bincount(scenes,weights=m[:,k],minlength=S)/cnt for k in range(m.shape[1])],1)
    return frac.min(1), frac
mrb,fb=scene_mr(mb); mrr,fr=scene_mr(mr)
print('INTERPRET-like MR base %.4f refined %.4f'%(mrb.mean(), mrr.mean()))
print('per-world miss rate base', mb.mean(0).round(4), 'refined', mr.mean(0).round(4))
print('lat miss share base %.4f ref %.4f ; lon miss share base %.4f ref %.4f'%((np.abs(latb)>1).mean(),(np.abs(latr)>1).mean(),(np.abs(lonb)>tau[:,None]).mean(),(np.abs(lonr)>tau[:,None]).mean()))
worse=(mrr>mrb).sum(); better=(mrr<mrb).sum(); print('scenes MR worse',worse,'better',better,'of',S)
# FDE per world
fde_b=np.linalg.norm(B[:,:,-1]-gt[:,None,-1],axis=-1); fde_r=np.linalg.norm(R[:,:,-1]-gt[:,None,-1],axis=-1)
print('mean FDE per world base',fde_b.mean(0).round(3),'ref',fde_r.mean(0).round(3))
# by speed bin: misses
for lo,hi in [(0,1.4),(1.4,4),(4,8),(8,11),(11,99)]:
    s=(spd>=lo)&(spd<hi)
    print(f'speed {lo}-{hi} n {s.sum()} tau {tau[s].mean():.2f} lonmiss b {(np.abs(lonb[s])>tau[s,None]).mean():.4f} r {(np.abs(lonr[s])>tau[s,None]).mean():.4f} latmiss b {(np.abs(latb[s])>1).mean():.4f} r {(np.abs(latr[s])>1).mean():.4f}')
