"""`srefiner` console script: one subcommand per task, each registered by its own module.

Modules are imported lazily so that `srefiner serve` never imports torch.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

# subcommand -> module exposing `register(subparsers)`; each module's parser sets `func`.
COMMANDS: dict[str, str] = {
    "data": "model.data.commands",
    "train-baseline": "model.baseline.commands",
    "predict-cache": "model.baseline.commands",
    "average-baseline": "model.baseline.commands",
    "crossfit": "model.baseline.crossfit",
    "physics": "model.physics",
    "train-refiner": "model.refiner.commands",
    "ablations": "model.refiner.commands",
    "refiner-report": "model.refiner.report",
    "evaluate": "tools.evaluate",
    "plot": "tools.plot",
    "curves": "model.curves",
    "export": "model.export",
    "bench": "tools.bench",
    "serve": "service.cli",
    "refine": "tools.client_cli",
    "predict": "tools.client_cli",
    "loadtest": "tools.loadtest",
    "fuzz": "tools.fuzz",
}


def build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="srefiner", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    wanted = argv[0] if argv and argv[0] in COMMANDS else None
    modules = [COMMANDS[wanted]] if wanted else sorted(set(COMMANDS.values()))
    for name in dict.fromkeys(modules):
        try:
            importlib.import_module(name).register(sub)
        except ImportError as e:  # a missing extra (e.g. torch in the serving image) hides those commands
            if wanted:
                raise SystemExit(f"srefiner {wanted}: cannot load {name}: {e}") from e
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand. A wrong model directory or data root (`ContractError`, `DataError`: the message names
    the file), or a server that cannot be reached or refuses a call (`ServerUnavailable`, `grpc.RpcError`), is one
    line, not a traceback; SREFINER_TRACEBACK=1 shows the traceback instead."""
    from model.data.errors import DataError

    user_errors: tuple[type[Exception], ...] = (DataError,)
    try:  # grpc is the serve extra; without it no command can load a model or call a server, nor raise these
        import grpc

        from service.errors import ContractError, ServerUnavailable

        user_errors = (*user_errors, ContractError, ServerUnavailable, grpc.RpcError)
    except ImportError:
        pass
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except user_errors as e:
        if os.environ.get("SREFINER_TRACEBACK") == "1":
            raise
        raise SystemExit(f"srefiner {args.command}: {_one_line(e)}") from e


def _one_line(e: Exception) -> str:
    """The error as one line; a failed RPC as its status code and details (a server's answer, or gRPC's own
    UNAVAILABLE when nothing listens at the target)."""
    code, details = getattr(e, "code", None), getattr(e, "details", None)
    if callable(code) and callable(details):  # grpc.RpcError raised by a call
        status = code()
        text = f"RPC failed: {getattr(status, 'name', status)}: {details() or ''}"
    else:
        text = str(e) or type(e).__name__
    return " ".join(text.split())


if __name__ == "__main__":
    raise SystemExit(main())
