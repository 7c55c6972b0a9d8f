#!/usr/bin/env bash
# Installs what is missing, builds, and starts the prediction server on the shipped default model
# (models/cnn_lstm_us101.safetensors as `cnn_lstm`) on 127.0.0.1:50051, metrics on
# 127.0.0.1:9464. Arguments are passed to trajpred-server (see `scripts/run.sh --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release --target trajpred-server trajpred-client trajpred-load
if [ ! -f models/cnn_lstm_us101.safetensors ] && [[ " $* " != *" --model"* ]]; then
  echo "run.sh: models/cnn_lstm_us101.safetensors is not there yet; the server reports" \
       "NOT_SERVING until it appears (or pass --model=NAME=PATH,...)" >&2
fi
exec ./build/release/server/trajpred-server "$@"
