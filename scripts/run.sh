#!/usr/bin/env bash
# Installs what is missing, builds, and starts the prediction server on 127.0.0.1:50051, metrics
# on 127.0.0.1:9464. Arguments are passed to trajpred-server (see `scripts/run.sh --help`).
#
# The default model is `vanilla_lstm` (models/vanilla_lstm_empty_slots_us101.safetensors): it has
# the lowest 5 s RMSE on held-out vehicles in the vehicle 5-fold table of every vehicle in
# docs/RESULTS.md (5.38 m; the CNN-LSTM trained with empty slots 5.64 m, constant velocity
# 6.37 m). `cnn_lstm` is served beside it (models/cnn_lstm_empty_slots_us101.safetensors, the
# paper's model trained with empty slots, so it answers every vehicle with its own history);
# pass --model=NAME=PATH,... to serve something else.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release --target trajpred-server trajpred-client trajpred-load
default=models/vanilla_lstm_empty_slots_us101.safetensors
beside=models/cnn_lstm_empty_slots_us101.safetensors
if [[ " $* " != *" --model"* ]]; then
  set -- "--model=vanilla_lstm=$default,cnn_lstm=$beside" "$@"
  for f in "$default" "$beside"; do
    if [ ! -f "$f" ]; then
      echo "run.sh: $f is not there yet; the server reports NOT_SERVING until it appears" >&2
    fi
  done
fi
exec ./build/release/server/trajpred-server "$@"
