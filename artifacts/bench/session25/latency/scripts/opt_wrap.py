"""python opt_wrap.py srefiner-args...: srefiner with extra grpc options from env GRPC_EXTRA (JSON list of [k, v])
appended to every aio server and to the load test's channels."""
import json, os, sys
sys.path.insert(0, '/work/main')
import grpc
extra = [tuple(x) for x in json.loads(os.environ.get('GRPC_EXTRA', '[]'))]
_srv = grpc.aio.server
def server(*a, options=None, **k):
    return _srv(*a, options=list(options or []) + extra, **k)
grpc.aio.server = server
import service.client as sc
_co = sc.channel_options
def co(*a, **k): return _co(*a, **k) + extra
sc.channel_options = co
import tools.loadtest as lt
lt.channel_options = co
from tools.cli import main
sys.exit(main(sys.argv[1:]))
