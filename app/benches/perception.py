"""`curlbot bench perception`: inference time per swipe, training throughput, parameters and FLOPs.

Reference input (seed 001 Table II setting): one 4.8 s sound at 44.1 kHz in paper framing =
1322 frames of 24 MFCCs. The paper-width MTCNN costs about 7.0 GFLOP on it; at this CPU's
~277 GFLOP/s float32 matrix multiply the floor is ~26 ms, the target <= 50 ms (features +
network), and training >= 5 recordings/s. Figures are medians of repeated runs; wall-clock
figures depend on what else runs on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from app.argtypes import positive_int

NAME = "perception"
HELP = "MTCNN inference time per swipe, training throughput, parameters and FLOPs"

#: float32 matmul throughput of this 2-core CPU [FLOP/s] (measured for the project brief).
CPU_MATMUL_FLOPS = 277e9
SOUND_RATE_HZ = 44100.0
SOUND_DURATION_S = 4.8


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threads", type=positive_int, default=2, help="torch threads (default: %(default)s)")
    parser.add_argument("--repeats", type=positive_int, default=10, help="timed repeats (default: %(default)s)")
    parser.add_argument("--train-batches", type=positive_int, default=3, help="timed training batches (default: %(default)s)")


def _median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def run(args: argparse.Namespace) -> dict:
    import torch

    from perception import models
    from perception.features import extract
    from perception.models.mtcnn import conv_flops
    from perception.training import load_config

    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(int(SOUND_RATE_HZ * SOUND_DURATION_S)) * 0.1
    out: dict = {"threads": args.threads, "input": f"{SOUND_DURATION_S} s sound at {SOUND_RATE_HZ:.0f} Hz, paper framing"}
    for name in ("paper", "default"):
        cfg = load_config(name)
        feat = extract(x, SOUND_RATE_HZ, cfg.features)
        model = models.build(cfg.model, ["sound"], {"sound": cfg.features.dim}, 7, **cfg.model_params)
        model.eval()
        inp = {"sound": feat[None]}
        flops = conv_flops(model, inp)
        params = sum(p.numel() for p in model.parameters())
        t_feat = _median_time(lambda: extract(x, SOUND_RATE_HZ, cfg.features), args.repeats)
        with torch.no_grad():
            t_net = _median_time(lambda: model(inp), args.repeats)
        floor = flops / CPU_MATMUL_FLOPS
        res = {"frames": int(feat.shape[0]), "params": int(params), "gflop_per_swipe": flops / 1e9,
               "features_ms": 1e3 * t_feat, "network_ms": 1e3 * t_net, "inference_ms": 1e3 * (t_feat + t_net),
               "floor_ms": 1e3 * floor, "fraction_of_floor": floor / (t_feat + t_net),
               "network_gflops_per_s": flops / t_net / 1e9}
        # training throughput: batches of 32 whole recordings (paper) or crops (default config)
        model.train()
        opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
        frames = cfg.crop_frames or int(feat.shape[0])
        xb = {"sound": torch.randn(cfg.batch_size, frames, cfg.features.dim)}
        yb = torch.randint(0, 7, (cfg.batch_size,))

        def step():
            opt.zero_grad()
            torch.nn.functional.cross_entropy(model(xb), yb).backward()
            opt.step()
        t_step = _median_time(step, args.train_batches)
        res["train_input_frames"] = frames
        res["train_recordings_per_s"] = cfg.batch_size / t_step
        if cfg.crop_frames:
            res["train_note"] = f"one {cfg.crop_frames}-frame crop per recording per step, as the config trains"
        out[f"{name}_widths"] = res
    p = out["paper_widths"]
    out["targets"] = {"inference_ms_max": 50.0, "paper_inference_ms": p["inference_ms"],
                      "inference_met": p["inference_ms"] <= 50.0,
                      "train_recordings_per_s_min": 5.0, "paper_train_recordings_per_s": p["train_recordings_per_s"],
                      "train_met": p["train_recordings_per_s"] >= 5.0,
                      "paper_fraction_of_floor": p["fraction_of_floor"]}
    return out
