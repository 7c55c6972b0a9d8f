#!/usr/bin/env bash
# Installs what is missing, builds, and starts the prediction server on 127.0.0.1:50051, metrics
# on 127.0.0.1:9464. Arguments are passed to trajpred-server (see `scripts/run.sh --help`).
#
# The default model is `cnn_lstm` (models/cnn_lstm_sumo_finetuned_us101.safetensors, the paper's
# CNN-LSTM pre-trained on simulated US-101 corridors and fine-tuned on the chunk with empty
# slots): it has the lowest 5 s RMSE on held-out vehicles in the vehicle 5-fold table of every
# vehicle in docs/RESULTS.md (5.06 m; the ego-only LSTM 5.38 m, constant velocity 6.37 m).
# `vanilla_lstm` is served beside it (models/vanilla_lstm_empty_slots_us101.safetensors); both
# answer every vehicle with its own 3 s history. Pass --model=NAME=PATH,... to serve others.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release --target trajpred-server trajpred-client trajpred-load
default=models/cnn_lstm_sumo_finetuned_us101.safetensors
beside=models/vanilla_lstm_empty_slots_us101.safetensors
if [[ " $* " != *" --model"* ]]; then
  set -- "--model=cnn_lstm=$default,vanilla_lstm=$beside" "$@"
  for f in "$default" "$beside"; do
    if [ ! -f "$f" ]; then
      echo "run.sh: $f is not there yet; the server reports NOT_SERVING until it appears" >&2
    fi
  done
fi
exec ./build/release/server/trajpred-server "$@"
