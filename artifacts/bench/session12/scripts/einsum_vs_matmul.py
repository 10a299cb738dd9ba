"""Session 12 ad-hoc script, archived as it ran. Standalone microbenchmark: the baseline attention as einsum vs batched MatMul at its shapes, exported and timed in onnxruntime (1 thread). Run from the repository root: .venv/bin/python artifacts/bench/session12/scripts/einsum_vs_matmul.py"""
import torch, time, numpy as np, onnxruntime as ort, io, warnings
warnings.filterwarnings('ignore')
H,D=8,16
def ein(q,kp,vp,kn,vn,mask,node):
    logits=torch.einsum("bwihd,bijhd->bwhij",q,kp)
    if node: logits=logits+torch.einsum("bwihd,bwjhd->bwhij",q,kn)
    attn=torch.softmax(logits.masked_fill(~mask[:,None,None],-50.),-1)
    out=torch.einsum("bwhij,bijhd->bwihd",attn,vp)
    if node: out=out+torch.einsum("bwhij,bwjhd->bwihd",attn,vn)
    return out
def mm(q,kp,vp,kn,vn,mask,node):
    # pair term: batch (b, i, h), contract d: (b,i,h,w,d) @ (b,i,h,d,j) -> (b,i,h,w,j)
    qi=q.permute(0,2,3,1,4)
    logits=torch.matmul(qi,kp.permute(0,1,3,4,2)).permute(0,3,2,1,4)  # (b,w,h,i,j)
    if node:
        logits=logits+torch.matmul(q.transpose(2,3),kn.permute(0,1,3,4,2))  # (b,w,h,i,d)@(b,w,h,d,j)
    attn=torch.softmax(logits.masked_fill(~mask[:,None,None],-50.),-1)
    out=torch.matmul(attn.permute(0,3,2,1,4),vp.transpose(2,3)).permute(0,3,1,2,4)  # (b,i,h,w,j)@(b,i,h,j,d)->(b,w,i,h,d)
    if node:
        out=out+torch.matmul(attn,vn.transpose(2,3)).transpose(2,3)  # (b,w,h,i,d)->(b,w,i,h,d)
    return out
class Mod(torch.nn.Module):
    def __init__(s,f,node): super().__init__(); s.f=f; s.node=node
    def forward(s,*a): return s.f(*a,s.node)
def bench(mod,inp):
    f=io.BytesIO(); torch.onnx.export(mod,inp,f,dynamo=False,opset_version=17)
    o=ort.SessionOptions(); o.intra_op_num_threads=1
    s=ort.InferenceSession(f.getvalue(),o,providers=['CPUExecutionProvider'])
    names=[i.name for i in s.get_inputs()]
    allf={f'i{n}':x.numpy() for n,x in enumerate(inp)}
    feed={nm:x.numpy() for nm,x in zip([f'input.{i}' for i in range(6)],inp)}
    feed={i.name:v for i,v in zip(s.get_inputs(),[x.numpy() for x in inp] if len(names)==6 else [x.numpy() for n,x in enumerate(inp) if n in (0,1,2,5)])}
    for _ in range(50): r=s.run(None,feed)
    ts=[]
    for _ in range(7):
        t=time.perf_counter()
        for _ in range(300): s.run(None,feed)
        ts.append((time.perf_counter()-t)/300*1e6)
    return np.median(ts), r[0]
for W,A,J,node in ((1,10,17,False),(1,10,10,True),(6,10,17,False),(6,10,10,True),(6,32,17,False),(6,32,32,True)):
    inp=(torch.randn(1,W,A,H,D),torch.randn(1,A,J,H,D),torch.randn(1,A,J,H,D),torch.randn(1,W,J,H,D),torch.randn(1,W,J,H,D),torch.rand(1,A,J)>0.3)
    with torch.no_grad(): d0=(ein(*inp,node)-mm(*inp,node)).abs().max().item()
    te,re=bench(Mod(ein,node),inp); tm,rm=bench(Mod(mm,node),inp)
    print(W,A,J,node,'einsum %.1f us  matmul %.1f us  ratio %.2f torchdiff %.1e ortdiff %.1e'%(te,tm,tm/te,d0,np.abs(re-rm).max()))
