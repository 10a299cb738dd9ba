import json, collections, sys, statistics as st
T=json.load(open(sys.argv[1]))
by=collections.defaultdict(list)
for tid,t0,t1,q in T: by[tid].append((t0,t1,q))
for tid,L in by.items():
    L.sort(); busy=sum(b-a for a,b,_ in L); span=L[-1][1]-L[0][0]
    gaps=[(L[i+1][0]-L[i][1], L[i][2]) for i in range(len(L)-1)]
    gq=sorted(g for g,q in gaps if q>0); g0=[g for g,q in gaps if q==0]
    print('runs',len(L),'busy %.1f%%'%(100*busy/span), 'run mean %.2f ms'%(1e3*busy/len(L)), 'gaps(queue>0) n=%d mean %.3f p50 %.3f p90 %.3f'%(len(gq), 1e3*st.mean(gq), 1e3*st.median(gq), 1e3*gq[int(.9*len(gq))]) if gq else '', '| gaps(queue empty) n=%d mean %.3f ms'%(len(g0), 1e3*st.mean(g0)) if g0 else '')
