"""Training loop: resumable state, and torchrun DDP keeps replicas identical (gloo, 2 processes)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch
from helpers import SMALL_RECORDING, assert_replicas_identical_and_trained, torchrun_replicas

from model.data.dataset import SceneDataset
from model.harness import Dist, load_checkpoint
from model.refiner.config import RefinerConfig, TrainConfig
from model.refiner.train import run_net, to_device
from model.refiner.train import trainer as make_trainer

REPO = Path(__file__).resolve().parents[2]
RECORDING = SMALL_RECORDING


@pytest.fixture(scope="module")
def cache_dir(data_root, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("refiner_cache")
    SceneDataset(path, [RECORDING], data_root=data_root)
    return path


def _cfg(cache_dir: Path, out: Path, **kw) -> TrainConfig:
    return TrainConfig(
        model=RefinerConfig(dropout=0.0),
        cache_dir=str(cache_dir),
        pred_dir=str(out / "none"),
        out_dir=str(out),
        epochs=2,
        batch_size=4,
        warmup_steps=2,
        max_train_scenes=8,
        max_val_scenes=8,
        fallback_modes="physics",
        **kw,
    )


def test_epoch_validate_checkpoint_and_resume(cache_dir, tmp_path):
    ds = SceneDataset(cache_dir, [RECORDING])
    cfg = _cfg(cache_dir, tmp_path)
    trainer = make_trainer(cfg, Dist(), ds, ds)
    stats = trainer.train_epoch()
    trainer.epoch += 1
    trainer.batch_in_epoch = 0
    val = trainer.task.validate()
    trainer.save()
    assert stats["scenes_per_s"] > 0 and trainer.step == 2
    assert val["scenes"] == 8 and 0 < val["minJointFDE"] < 50 and "input_minJointFDE" in val
    resumed = make_trainer(cfg, Dist(), ds, ds)
    assert resumed.resume()
    assert (resumed.epoch, resumed.step) == (1, 2)
    for a, b in zip(trainer.task.net.parameters(), resumed.task.net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert resumed.sched.get_last_lr() == trainer.sched.get_last_lr()
    assert resumed.task.modes.rng.bit_generator.state == trainer.task.modes.rng.bit_generator.state
    best = resumed.fit(on_best=lambda h, b: (h.out / "best_metrics.json").write_text("{}"))
    assert best["epoch"] == 2 and (tmp_path / "best.pt").exists() and (tmp_path / "best_metrics.json").exists()
    assert (tmp_path / "log.jsonl").read_text().count('"kind": "epoch"') == 1
    shipped = load_checkpoint(tmp_path / "best.pt")  # the one schema, weights-only
    assert set(shipped) == {"config", "state_dict", "meta"} and "train_state" not in shipped["meta"]
    assert shipped["config"]["dim"] == cfg.model.dim and shipped["meta"]["epoch"] == 2
    assert shipped["meta"]["train_config"]["epochs"] == 2
    assert shipped["meta"]["val_metrics"]["minJointFDE"] == best["minJointFDE"]


@pytest.mark.integration
def test_torchrun_ddp_replicas_stay_identical(cache_dir, tmp_path):
    ranks = torchrun_replicas(REPO / "tests" / "refiner" / "ddp_worker.py", cache_dir, tmp_path, timeout=120)
    assert_replicas_identical_and_trained(ranks, steps=2)  # 8 scenes, batches of 2, sharded over 2 ranks


def test_mixed_training_inputs_come_from_the_second_forecaster_per_scene(real_scenes, tmp_path):
    import numpy as np

    from model.data.scene import collate
    from model.refiner.data import save_predictions
    from model.refiner.train import ModeSource

    scenes = real_scenes[:4]
    rec = scenes[0].recording
    ids = [(s.recording, s.window) for s in scenes]
    for name, value in (("main", 1.0), ("other", 2.0)):
        modes = [np.full((s.num_agents, 6, 30, 2), value, np.float32) for s in scenes]
        save_predictions(tmp_path / name, rec, modes, [s.window for s in scenes])
    batch = collate(scenes)
    cfg = TrainConfig(pred_dir=str(tmp_path / "main"), mix_pred_dir=str(tmp_path / "other"), mix_prob=0.5)
    src = ModeSource(cfg, [rec])
    per_scene = src(batch, ids, augment=True)[:, 0, 0, 0, 0]  # first agent of every scene
    assert set(per_scene.tolist()) == {1.0, 2.0}  # seed 0 draws both sources among 4 scenes
    assert (src(batch, ids, augment=False)[batch.agent_mask] == 1.0).all()  # validation reads pred_dir only
    with pytest.raises(ValueError, match="mix_pred_dir"):
        TrainConfig(mix_prob=0.5)


def test_degraded_forecaster_is_a_third_training_source_never_in_validation(real_scenes, tmp_path):
    import numpy as np

    from model.data.scene import collate
    from model.refiner.data import save_predictions
    from model.refiner.train import ModeSource

    scenes = real_scenes[:8]
    rec = scenes[0].recording
    ids = [(s.recording, s.window) for s in scenes]
    for name, value in (("main", 1.0), ("other", 2.0), ("degraded", 3.0)):
        modes = [np.full((s.num_agents, 6, 30, 2), value, np.float32) for s in scenes]
        save_predictions(tmp_path / name, rec, modes, [s.window for s in scenes])
    batch = collate(scenes)
    cfg = TrainConfig(
        pred_dir=str(tmp_path / "main"),
        mix_pred_dir=str(tmp_path / "other"),
        mix_prob=0.5,
        degraded_pred_dir=str(tmp_path / "degraded"),
        degraded_prob=0.5,
    )
    src = ModeSource(cfg, [rec])
    drawn = np.concatenate([src(batch, ids, augment=True)[:, 0, 0, 0, 0] for _ in range(3)])
    assert set(drawn.tolist()) == {1.0, 2.0, 3.0}  # every source drawn over 24 scene draws (seed 0)
    assert (src(batch, ids, augment=False)[batch.agent_mask] == 1.0).all()  # validation reads pred_dir only
    with pytest.raises(ValueError, match="degraded_pred_dir"):
        TrainConfig(degraded_prob=0.2)


def test_physics_inputs_mixed_per_scene_and_never_in_validation(real_scenes, tmp_path):
    import numpy as np

    from model.data.scene import collate
    from model.physics import predict_physics
    from model.refiner.data import save_predictions
    from model.refiner.train import ModeSource

    scenes = real_scenes[:8]
    rec = scenes[0].recording
    ids = [(s.recording, s.window) for s in scenes]
    save_predictions(
        tmp_path / "main",
        rec,
        [np.full((s.num_agents, 6, 30, 2), 1e3, np.float32) for s in scenes],
        [s.window for s in scenes],
    )
    batch = collate(scenes)
    physics = predict_physics(batch.hist_xy, batch.hist_mask, batch.pose)
    src = ModeSource(TrainConfig(pred_dir=str(tmp_path / "main"), physics_prob=0.5), [rec])
    got = src(batch, ids, augment=True)
    from_physics = [bool(np.array_equal(got[i], physics[i])) for i in range(len(scenes))]
    cached = [bool((got[i][batch.agent_mask[i]] == 1e3).all()) for i in range(len(scenes))]
    assert any(from_physics) and any(cached) and all(p != c for p, c in zip(from_physics, cached, strict=True))
    assert (src(batch, ids, augment=False)[batch.agent_mask] == 1e3).all()
    with pytest.raises(ValueError, match="physics_prob"):
        TrainConfig(physics_prob=1.5)


def test_init_checkpoint_starts_from_its_weights_and_val_physics_is_logged(cache_dir, tmp_path):
    ds = SceneDataset(cache_dir, [RECORDING])
    first = make_trainer(_cfg(cache_dir, tmp_path / "a"), Dist(), ds, ds)
    first.train_epoch()
    first.save()
    cfg = _cfg(cache_dir, tmp_path / "b", init_checkpoint=str(tmp_path / "a" / "last.pt"), val_physics=True)
    second = make_trainer(cfg, Dist(), ds, ds)
    for a, b in zip(first.task.net.parameters(), second.task.net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert [run["step"] for run in second.lineage] == [2]  # the run it started from is recorded
    val = second.task.validate()
    # fallback_modes="physics" with no cached predictions: both sections refine the same physics modes
    assert val["physics_input_minJointFDE"] == val["input_minJointFDE"] > 0
    assert val["physics_minJointFDE"] == pytest.approx(val["minJointFDE"], rel=1e-6)


def test_a_stopped_and_resumed_run_equals_an_uninterrupted_one(cache_dir, tmp_path):
    """Dropout, history dropout and mixed physics inputs draw from every RNG: resume must restore them all."""
    ds = SceneDataset(cache_dir, [RECORDING])
    kw = {"history_dropout": 0.3, "physics_prob": 0.5, "ckpt_every_steps": 1}

    def cfg(out):
        c = _cfg(cache_dir, out, **kw)
        return replace(c, model=replace(c.model, dropout=0.2))

    straight = make_trainer(cfg(tmp_path / "a"), Dist(), ds, None)
    straight.fit()
    first = make_trainer(cfg(tmp_path / "b"), Dist(), ds, None)
    first.train_epoch()  # stopped after epoch 0's first step would also do; last.pt is written every step
    torch.manual_seed(123)  # a different process would start from other RNG states
    resumed = make_trainer(cfg(tmp_path / "b"), Dist(), ds, None)
    assert resumed.resume() and resumed.step == 2
    resumed.fit()
    for a, b in zip(straight.task.net.parameters(), resumed.task.net.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_a_narrower_student_learns_from_a_teacher_and_the_teacher_stays_frozen(cache_dir, tmp_path):
    """Distillation: the distance to a (wider) teacher's output falls with training, the teacher's weights never
    move, and the distance is the mean Euclidean one over real agents only (a 3-4-5 case, padding ignored)."""
    from model.refiner.loss import distill_loss

    ds = SceneDataset(cache_dir, [RECORDING])
    wide = make_trainer(_cfg(cache_dir, tmp_path / "teacher"), Dist(), ds, None)
    wide.train_epoch()
    wide.save()
    teacher_ckpt = str(tmp_path / "teacher" / "last.pt")
    c = _cfg(cache_dir, tmp_path / "student", teacher_checkpoint=teacher_ckpt, distill_weight=1.0)
    narrow = replace(c, epochs=8, model=replace(c.model, dim=16, heads=2))
    student = make_trainer(narrow, Dist(), ds, None)
    task = student.task
    before = [p.clone() for p in task.teacher.parameters()]
    idx = task.train_batches(0, Dist())[0]

    def distance() -> float:
        batch, modes, _ = task.prepare(ds, idx)
        x = to_device(batch, modes, torch.device("cpu"))
        with torch.no_grad():
            return float(distill_loss(run_net(task.net, x)[-1], run_net(task.teacher, x)[-1], x["agent_mask"]))

    start = distance()
    student.fit()  # narrow.epochs = 8
    distilled = distance()
    alone = make_trainer(replace(narrow, distill_weight=0.0, teacher_checkpoint=""), Dist(), ds, None)
    alone.fit()
    task.net = alone.task.net  # the same student trained on the ground truth alone
    assert distilled < start and distilled < distance()
    for a, b in zip(before, task.teacher.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    teacher = torch.zeros(2, 3, 6, 30, 2)
    mask = torch.tensor([[True, True, False], [True, False, False]])
    student = teacher + torch.tensor([3.0, 4.0])
    student[~mask] = 1e6  # padded agents: never counted
    assert float(distill_loss(student, teacher, mask)) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="teacher_checkpoint"):
        TrainConfig(distill_weight=1.0)
    from model.harness import save_checkpoint
    from model.refiner.config import config_to_dict
    from model.refiner.network import SRefiner

    reads_embeddings = RefinerConfig(dropout=0.0, mode_embed_dim=16)
    save_checkpoint(tmp_path / "emb.pt", config_to_dict(reads_embeddings), SRefiner(reads_embeddings).state_dict(), {})
    with pytest.raises(ValueError, match="teacher .* reads mode embeddings of size 16"):
        make_trainer(replace(narrow, teacher_checkpoint=str(tmp_path / "emb.pt")), Dist(), ds, None)
