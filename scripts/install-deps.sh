#!/usr/bin/env bash
# Installs every Debian 12 package trajpred needs to build, test, benchmark, fuzz (clang-14 and
# libFuzzer, for scripts/fuzz.sh), run its PyTorch reference, build and test the container image
# (podman, runc, debootstrap), run the Kubernetes Deployment as a pod (catatonit: the infra
# process of every pod `podman kube play` starts), check the Kubernetes manifests
# (python3-kubernetes) and run SUMO scenarios (sumo, sumo-tools; FCD files are read with
# expat). Idempotent: packages already present are left alone.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config clang-format clang-14 libfuzzer-14-dev
  libeigen3-dev libabsl-dev
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  nlohmann-json3-dev zlib1g-dev libssl-dev openssl prometheus-cpp-dev
  python3 python3-torch python3-numpy python3-grpcio python3-protobuf
  python3-pytest python3-yaml python3-venv python3-pip python3-setuptools python3-wheel
  prometheus
  podman runc debootstrap catatonit python3-kubernetes
  sumo sumo-tools libexpat1-dev
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
