"""srefiner serve with per-request / per-batch timestamps (probe; writes /tmp/s23/trace.json at SIGTERM)."""
import asyncio, json, sys, threading, time, atexit, contextvars, itertools
SEQ = contextvars.ContextVar('seq', default=-1); CNT = itertools.count()
sys.path.insert(0, '/work/main')
import service.batcher as B
import service.servicer as S
REQ, BAT = [], []
_OrigJob = B._Job
def TJob(*a, **k):
    j = _OrigJob(*a, **k)
    j.task = SEQ.get()
    return j
B._Job = TJob
orig_run = B.MicroBatcher._run_on_worker
def run_on_worker(self, batch, handed):
    t0 = time.monotonic()
    out = orig_run(self, batch, handed)
    t1 = time.monotonic()
    BAT.append(dict(start=t0, end=t1, thread=threading.get_ident(), jobs=[(j.task, j.enqueued, sum(s.num_agents for s in j.scenes)) for j in batch], created=getattr(handed, 'created', None)))
    return out
B.MicroBatcher._run_on_worker = run_on_worker
orig_refine = S.RefinerServicer.Refine
async def refine(self, request, context):
    t0 = time.monotonic(); n = next(CNT); SEQ.set(n)
    try:
        return await orig_refine(self, request, context)
    finally:
        REQ.append(dict(task=n, t_in=t0, t_out=time.monotonic()))
S.RefinerServicer.Refine = refine
def dump():
    json.dump(dict(req=REQ, bat=BAT), open('/tmp/s23/trace.json', 'w'))
atexit.register(dump)
from tools.cli import main
sys.argv = ['srefiner', 'serve'] + sys.argv[1:]
main()
