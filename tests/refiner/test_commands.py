"""`train-refiner --set KEY=VALUE`: typed overrides of any config key, clear errors for unknown ones."""

from __future__ import annotations

import pytest

from model.cli_args import parse_settings as _settings
from model.refiner.commands import DEFAULT_CONFIG
from model.refiner.config import load_config


def test_settings_are_json_typed_and_reach_both_config_levels():
    values = _settings(["context=false", "dim=128", "lr=1e-4", "pred_dir=.cache/x", "topology=braid"])
    assert values == {"context": False, "dim": 128, "lr": 1e-4, "pred_dir": ".cache/x", "topology": "braid"}
    cfg = load_config(DEFAULT_CONFIG, **values)
    assert (cfg.model.context, cfg.model.dim, cfg.model.topology) == (False, 128, "braid")
    assert (cfg.lr, cfg.pred_dir) == (1e-4, ".cache/x")


def test_the_shipped_recipe_is_the_scene_aware_refiner_on_mixed_out_of_fold_and_served_modes():
    cfg = load_config(DEFAULT_CONFIG)
    assert cfg.model.context and not cfg.model.shared_iterations and cfg.model.heads == 8
    assert cfg.pred_dir.endswith("oof") and cfg.mix_pred_dir.endswith("baseline") and cfg.mix_prob == 0.5
    assert 0 < cfg.history_dropout < 1


@pytest.mark.parametrize("item", ["context", "=1", "nope"])
def test_malformed_settings_are_refused(item):
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        _settings([item])


def test_unknown_keys_are_refused_by_name():
    with pytest.raises(ValueError, match="contxt"):
        load_config(DEFAULT_CONFIG, contxt=True)
