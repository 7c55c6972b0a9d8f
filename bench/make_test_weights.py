#!/usr/bin/python3
"""Writes a servable weights file with PyTorch-default initialisation, for benchmarks run before a
trained model exists: /usr/bin/python3 bench/make_test_weights.py OUT [--arch cnn_lstm] [--seed 1]"""
import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "tests", "reference"))
import torch  # noqa: E402
import trajpred_ref  # noqa: E402

parser = argparse.ArgumentParser()
parser.add_argument("out")
parser.add_argument("--arch", default="cnn_lstm")
parser.add_argument("--seed", type=int, default=1)
args = parser.parse_args()
torch.manual_seed(args.seed)
model = trajpred_ref.TrajPred(args.arch)
trajpred_ref.save_safetensors(args.out, model.state_dict(),
                              {"architecture": args.arch, "units": "ft", "seed": args.seed,
                               "trained": "no (PyTorch default initialisation)"})
