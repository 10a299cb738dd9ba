"""summ.py OUT: what cpu.sh prints after its run (it calls this), from the files it saved (OUT.json, .t0/.t1, .s0/.s1, .client, .metrics)."""
import sys

def threads_and_cpu():
    import json
    o=sys.argv[1]; r=json.load(open(o+'.json')); n=r['throughput_scenes_per_s']*r['wall_s']
    a={l.split()[0]:(l.split()[1],int(l.split()[2])) for l in open(o+'.t0')}
    b={l.split()[0]:(l.split()[1],int(l.split()[2])) for l in open(o+'.t1')}
    A={l.split()[0]:list(map(int,l.split()[3:6])) for l in open(o+'.t0')}
    W=r['wall_s']
    for l in open(o+'.t1'):
        f=l.split(); t=f[0]; x=list(map(int,f[3:6])); y=A.get(t,[0,0,0]); d=[p-q for p,q in zip(x,y)]
        if d[0]>1e7: print('thread',f[1],'run %.1f%% runq-wait %.1f%% offcpu-other %.1f%% slices/s %.0f'%(100*d[0]/1e9/W,100*d[1]/1e9/W,100-100*(d[0]+d[1])/1e9/W,d[2]/W))
    tot=0; agg={}
    for t,(c,v) in b.items():
        d=v-a.get(t,(c,0))[1]; tot+=d; agg[c]=agg.get(c,0)+d
    print('scenes/s',round(r['throughput_scenes_per_s'],1),'p50/p99',round(r['latency_ms']['p50'],1),round(r['latency_ms']['p99'],1),'err',r['errors'],'hist',round(r.get('server_histogram',{}).get('ratio',0),3))
    print('server ms/scene %.3f'%(tot*10/n), {k:round(v*10/n,3) for k,v in sorted(agg.items(),key=lambda x:-x[1]) if v})
    u,s=open(o+'.client').read().split()[-2:]
    st0=list(map(int,open(o+'.s0').read().split()[1:])); st1=list(map(int,open(o+'.s1').read().split()[1:])); d=[y-x for x,y in zip(st0,st1)]; print('machine idle %.1f%%'%(100*(d[3]+d[4])/sum(d)))
    for l in open(o+'.metrics'):
        if l.startswith('srefiner_inference_seconds_sum') or l.startswith('srefiner_inference_seconds_count'): print(l.strip())
    print('client ms/scene (incl. setup) %.3f'%((float(u)+float(s))*1000/n))

def histogram_means():
    import re
    o=sys.argv[1]
    s={}; c={}
    for l in open(o+'.metrics'):
        m=re.match(r'(srefiner_(?:queue_time|inference|scene_latency|request_latency)_seconds)_(bucket|sum|count)\{(.*)\} (\S+)',l)
        if not m: continue
        n,k,lab,v=m.groups(); v=float(v)
        if k=='sum': s[n+'|'+lab]=s.get(n+'|'+lab,0)+v
        elif k=='count': c[n+'|'+lab]=c.get(n+'|'+lab,0)+v
    for k in sorted(s):
        if c[k]: print('%-70s mean %.2f ms n %d'%(k[:70],s[k]/c[k]*1e3,c[k]))

threads_and_cpu()
histogram_means()
