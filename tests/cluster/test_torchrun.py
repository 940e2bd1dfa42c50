"""`curlbot train` under torchrun: 2 CPU processes (gloo, loopback) learn like one, one checkpoint, rank 0 prints."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
import torch

from cluster_grid import synth
from perception.dataset import write_dataset
from perception.distributed import DistContext, rank_batch_size, shard
from perception.training import CONFIG_DIR, Classifier

#: every test here shares a fixture that trains or spawns workers for tens of seconds
pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _train(tmp_path, out: str, nproc: int) -> dict:
    cmd = [sys.executable, "-m", "app.cli", "train", "--data", str(tmp_path / "tiny.h5"), "--config",
           str(tmp_path / "ddp.toml"), "--out", str(tmp_path / out / "model.pt"), "--quiet"]
    if nproc > 1:
        cmd[1:3] = ["-m", "torch.distributed.run", "--nnodes", "1", "--nproc_per_node", str(nproc),
                    "--master_addr", "127.0.0.1", "--master_port", str(_free_port()), "-m", "app.cli"]
    env = {**os.environ, "GLOO_SOCKET_IFNAME": "lo", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.count('"checkpoint"') == 1  # one summary: rank 0's
    return json.loads(p.stdout[p.stdout.index("{"):])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ddp")
    write_dataset(tmp / "tiny.h5", synth(takes=4))  # 3 categories x 3 materials x 4 takes
    # the tests' tiny MTCNN (perception/configs/tiny.toml) with a quarter of the recordings for validation
    cfg = (CONFIG_DIR / "tiny.toml").read_text().replace("val_fraction = 0.0", "val_fraction = 0.25")
    (tmp / "ddp.toml").write_text(cfg.replace("epochs = 25", "epochs = 12"))
    return tmp, _train(tmp, "one", 1), _train(tmp, "two", 2), _train(tmp, "again", 2)


def test_two_processes_reach_the_validation_accuracy_of_one_and_write_one_checkpoint(runs):
    tmp, one, two, _ = runs
    assert two["distributed"] == {"world_size": 2, "backend": "gloo"} and "distributed" not in one
    assert one["n_val"] == two["n_val"] == 9 and one["n_fit"] == two["n_fit"] == 27  # same validation split
    acc1, acc2 = one["last"]["val_acc"], two["last"]["val_acc"]
    assert acc1 >= 0.75 and abs(acc2 - acc1) <= 2 / 9  # within two of the 9 validation recordings
    assert sorted(p.name for p in (tmp / "two").iterdir()) == ["model.pt"]  # no per-rank or temporary files
    clf = Classifier.load(tmp / "two" / "model.pt")
    d = clf.info["distributed"]
    # 27 fitting recordings: each rank a 14-recording shard, batches of 8 (= 16 / 2) per rank
    assert (d["world_size"], d["rank_shard"], d["rank_batch"]) == (2, 14, 8)
    hist = clf.info["history"]
    # per-rank batches of 8 make batch-norm statistics noisier: judge the loss by its best late epoch
    assert len(hist) == 12 and min(h["train_loss"] for h in hist[-4:]) < 0.3 * hist[0]["train_loss"]


def test_same_seed_same_distributed_run(runs):
    tmp, _, two, again = runs
    assert two == {**again, "checkpoint": two["checkpoint"]}
    a = Classifier.load(tmp / "two" / "model.pt").model.state_dict()
    b = Classifier.load(tmp / "again" / "model.pt").model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_distributed_sampler_shards_are_disjoint_equal_and_cover_the_permutation():
    perm = np.random.default_rng(0).permutation(27)
    parts = [shard(perm, DistContext(rank=r, world_size=4)) for r in range(4)]
    assert {len(p) for p in parts} == {7}  # 28 = 27 padded with the permutation's first index
    flat = np.concatenate(parts)
    assert sorted(set(flat.tolist())) == list(range(27)) and len(flat) == 28
    assert np.array_equal(np.sort(flat), np.sort(np.r_[perm, perm[:1]]))
    # like torch's DistributedSampler given the same order
    from torch.utils.data import DistributedSampler

    class Ordered(DistributedSampler):
        def __iter__(self):
            idx = perm.tolist()
            idx += idx[: self.total_size - len(idx)]
            return iter(idx[self.rank:self.total_size:self.num_replicas])

    for r in range(4):
        assert list(Ordered(list(range(27)), num_replicas=4, rank=r, shuffle=False)) == parts[r].tolist()
    assert shard(perm, DistContext()).tolist() == perm.tolist() and rank_batch_size(32, DistContext(0, 3)) == 11
