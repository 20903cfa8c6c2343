"""Training randomness is a pure function of (seed, epoch, index); shards by rank; Lightning keeps
our samplers and tells them the epoch."""

from __future__ import annotations

from types import SimpleNamespace

import lightning as L
import pytest
import torch
from lightning.fabric.utilities.data import _set_sampler_epoch

from vergnet.data.datamodule import GraspDataModule
from vergnet.data.samplers import EvalSampler, TrainSampler, epoch_order, item_seed
from vergnet.data.synthetic import ensure_synthetic


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return ensure_synthetic(
        tmp_path_factory.mktemp("samplers"),
        num_images=20,
        seed=4,
        image_size=(120, 160),
        progress=False,
    )


def make_dm(root, **kw):
    args = dict(
        root=str(root),
        input_size=32,
        crop_size=100,
        lowlight={"mode": "gamma", "gamma": 1.5, "noise_std": 0.05},
        batch_size=4,
        split={"train_fraction": 0.75, "val_fraction": 0.2},
        seed=7,
    )
    args.update(kw)
    dm = GraspDataModule(**args)
    dm.setup()
    return dm


def epoch_batches(dm: GraspDataModule, epoch: int) -> list[dict]:
    loader = dm.train_dataloader()
    _set_sampler_epoch(loader, epoch)  # what Lightning's fit loop calls before every epoch
    return list(loader)


def same(a: list[dict], b: list[dict]) -> bool:
    return len(a) == len(b) and all(
        x["id"] == y["id"] and torch.equal(x["x"], y["x"]) and torch.equal(x["matrix"], y["matrix"])
        for x, y in zip(a, b)
    )


def test_epoch_batches_do_not_depend_on_workers_history_or_global_rng(root):
    torch.manual_seed(0)
    a = epoch_batches(make_dm(root), 3)
    torch.manual_seed(123)  # the global RNG plays no part
    b = epoch_batches(make_dm(root, num_workers=2), 3)
    assert same(a, b)
    # epochs 0..2 iterated first, or not at all: epoch 3 is the same
    dm = make_dm(root)
    for epoch in range(3):
        epoch_batches(dm, epoch)
    assert same(epoch_batches(dm, 3), a)
    # other epochs and other seeds differ (order and augmentation)
    assert not same(epoch_batches(make_dm(root), 4), a)
    assert not same(epoch_batches(make_dm(root, seed=8), 3), a)


def test_item_seeds_and_orders_are_pure_functions():
    assert item_seed(7, 3, 5) == item_seed(7, 3, 5)
    assert len({item_seed(7, e, i, c) for e in range(3) for i in range(5) for c in range(2)}) == 30
    assert (epoch_order(1, 0, 10) == epoch_order(1, 0, 10)).all()
    assert not (epoch_order(1, 0, 10) == epoch_order(1, 1, 10)).all()
    assert sorted(epoch_order(1, 5, 10).tolist()) == list(range(10))


def test_train_shards_are_disjoint_and_equal_length():
    shards = []
    for rank in range(3):
        sampler = TrainSampler(10, seed=1, num_replicas=3, rank=rank)
        sampler.set_epoch(2)
        shards.append(list(sampler))
    assert [len(s) for s in shards] == [4, 4, 4]  # 10 padded to 12
    indices = [i for s in shards for i, _ in s]
    assert sorted(set(indices)) == list(range(10)) and len(indices) == 12
    seeds = [seed for s in shards for _, seed in s]
    assert len(set(seeds)) == 12  # a repeated image gets its own seed
    single = TrainSampler(10, seed=1)
    single.set_epoch(2)
    assert [i for i, _ in single] == epoch_order(1, 2, 10).tolist()


def test_two_ranks_cover_val_and_test_exactly_once(root):
    dm = make_dm(root)  # 3 val and 5 test images: odd sizes
    seen = {"val": [], "test": []}
    for rank in range(2):
        dm.trainer = SimpleNamespace(global_rank=rank, world_size=2)
        for split in seen:
            for batch in dm.eval_dataloader(split):
                seen[split] += batch["id"]
        train = dm.train_dataloader()
        assert isinstance(train.sampler, TrainSampler) and train.sampler.num_replicas == 2
    for split, ids in seen.items():
        assert sorted(ids) == sorted(r.id for r in dm.splits[split]), split
    assert len(dm.splits["val"]) % 2 == len(dm.splits["test"]) % 2 == 1  # unpadded cases


def test_eval_sampler_is_unpadded():
    assert [list(EvalSampler(5, 2, r)) for r in (0, 1)] == [[0, 2, 4], [1, 3]]
    assert len(EvalSampler(5, 2, 1)) == 2


class _Tiny(L.LightningModule):
    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.epochs_seen: list[int] = []

    def on_train_epoch_start(self):
        self.epochs_seen.append(self.trainer.train_dataloader.sampler.epoch)

    def training_step(self, batch, batch_idx):
        return (self.w * batch["x"].mean()).sum()

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def test_lightning_sets_the_epoch_and_keeps_our_sampler(root, monkeypatch):
    dm = make_dm(root)
    module = _Tiny()
    trainer = L.Trainer(
        max_epochs=3,
        limit_train_batches=1,
        limit_val_batches=0,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        accelerator="cpu",
        devices=1,
        use_distributed_sampler=True,
    )
    trainer.fit(module, datamodule=dm)
    assert module.epochs_seen == [0, 1, 2]
    assert isinstance(trainer.train_dataloader.sampler, TrainSampler)
    # Lightning injects a distributed sampler only when the loader's is not one already
    connector = trainer._data_connector
    accelerator = type(trainer._accelerator_connector)
    monkeypatch.setattr(accelerator, "is_distributed", property(lambda self: True))  # as DDP
    assert connector._requires_distributed_sampler(torch.utils.data.DataLoader(range(4)))
    assert not connector._requires_distributed_sampler(dm.train_dataloader())
    assert not connector._requires_distributed_sampler(dm.val_dataloader())


def test_a_resumed_run_continues_with_the_next_epochs_data(root, tmp_path):
    def trainer(epochs, **kw):
        return L.Trainer(
            max_epochs=epochs,
            limit_train_batches=1,
            limit_val_batches=0,
            logger=False,
            enable_progress_bar=False,
            enable_model_summary=False,
            accelerator="cpu",
            devices=1,
            **kw,
        )

    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp_path, save_last=True)
    first = _Tiny()
    trainer(1, callbacks=[ckpt]).fit(first, datamodule=make_dm(root))
    resumed = _Tiny()
    trainer(3, enable_checkpointing=False).fit(
        resumed, datamodule=make_dm(root), ckpt_path=tmp_path / "last.ckpt"
    )
    assert first.epochs_seen == [0] and resumed.epochs_seen == [1, 2]  # not epoch 0 again
