"""Where the project keeps what it builds, relative to the working directory (every command's default).

The service's own model directory default is `service.config.REPO_ROOT / "artifacts"` (the service reads nothing
else from `model` but the contract).
"""

from __future__ import annotations

from pathlib import Path

SCENE_CACHE = Path(".cache/scenes")  # `srefiner data preprocess`: scenes and maps per recording
PREDICTIONS = Path(".cache/predictions")
BASELINE_PREDICTIONS = PREDICTIONS / "baseline"  # `srefiner predict-cache`: the shipped baseline's modes
OOF_PREDICTIONS = PREDICTIONS / "oof"  # `srefiner crossfit`: out-of-fold modes
ARTIFACTS = Path("artifacts")  # shipped models, checkpoints, reports
BASELINE_CHECKPOINT = ARTIFACTS / "baseline.pt"
