"""Another runtime for the SkelUnet graph: OpenVINO's CPU plugin against onnxruntime, in the same run.

Runs the shipped graph on a 64² dungeon and on 256² and 1024² maps tiled from 64² dungeons (the network's
own regime), once in the project's onnxruntime session (``companion.skeleton.inference``: its options,
one or two intra-op threads) and once compiled by OpenVINO for the map's static shape (latency hint, one
stream, the same thread count), the two calls interleaved in every round. Prints each one's median, the
median of the paired ratios (OpenVINO / onnxruntime, < 1: OpenVINO faster), the largest difference in
probability and the free cells thresholded differently at 0.5.

OpenVINO is not a project dependency (its wheel is ~60 MB): ``pip install openvino`` into a scratch
environment with the project installed, then ``python benchmarks/study_openvino.py [--threads 1]``. The
results and the decision are in docs/skelunet.md ("Speed candidates (thirteenth session)").
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from companion.maps.dungeon import generate_dungeons
from companion.skeleton.features import model_input
from companion.skeleton.inference import INPUT_NAME, OUTPUT_NAME, OnnxSkelUnet
from companion.skeleton.skelunet import DEFAULT_MODEL_PATH, DEFAULT_THRESHOLD

SIZES = ((64, 1, 300), (256, 4, 40), (1024, 16, 8))  # side, tiles per side, rounds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="intra-op threads of both runtimes")
    ap.add_argument("--seed", type=int, default=4242)
    args = ap.parse_args(argv)
    try:
        import openvino
    except ImportError:
        print("needs OpenVINO: pip install openvino (not a project dependency)", file=sys.stderr)
        return 2
    runner = OnnxSkelUnet(DEFAULT_MODEL_PATH, threads=args.threads, device="cpu")
    core = openvino.Core()
    config = {"INFERENCE_NUM_THREADS": args.threads, "PERFORMANCE_HINT": "LATENCY", "NUM_STREAMS": 1}
    dungeons, _ = generate_dungeons(256, seed=args.seed)
    print(f"OpenVINO {openvino.__version__}, {args.threads} thread(s)")
    for side, k, rounds in SIZES:
        obstacle = np.block([[dungeons[(i * k + j) % len(dungeons)] for j in range(k)] for i in range(k)])
        x = model_input((obstacle != 0)[None], runner.arch)
        model = core.read_model(str(DEFAULT_MODEL_PATH))
        model.reshape(list(x.shape))
        request = core.compile_model(model, "CPU", config).create_infer_request()

        def ort_call(x: np.ndarray = x) -> np.ndarray:
            return runner.session.run([OUTPUT_NAME], {INPUT_NAME: x})[0]

        def ov_call(x: np.ndarray = x, request=request) -> np.ndarray:  # type: ignore[no-untyped-def]
            return request.infer({0: x})[0]

        a, b = ort_call(), ov_call()
        free = obstacle[:side, :side] == 0
        flipped = int(
            ((a[0, 0, :side, :side] >= DEFAULT_THRESHOLD) != (b[0, 0, :side, :side] >= DEFAULT_THRESHOLD))[
                free
            ].sum()
        )
        t_ort, t_ov = [], []
        for _ in range(rounds):
            t = time.perf_counter()
            ort_call()
            t_ort.append(time.perf_counter() - t)
            t = time.perf_counter()
            ov_call()
            t_ov.append(time.perf_counter() - t)
        ratio = float(np.median(np.array(t_ov) / np.array(t_ort)))
        print(
            f"{side}²: onnxruntime {np.median(t_ort) * 1e3:.3f} ms, OpenVINO {np.median(t_ov) * 1e3:.3f} ms, "
            f"paired ratio {ratio:.2f}; max |diff| {float(np.abs(a - b).max()):.1e}, "
            f"cells flipped at {DEFAULT_THRESHOLD}: {flipped} of {int(free.sum())}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
