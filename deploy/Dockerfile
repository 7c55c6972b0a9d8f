# trajpred-server image: `podman build -f deploy/Dockerfile -t trajpred-server .` (or `docker
# build`) from the checkout's root; deploy/build-image.sh does that and creates the base image
# where no registry is reachable. docs/DEPLOY.md explains running and deploying it.
#
# The binaries are built for the portable x86-64 baseline (TRAJPRED_NATIVE=OFF), so the image
# runs on any x86-64 node whatever CPU built it.

FROM debian:bookworm-slim AS build
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      cmake ninja-build g++ pkg-config \
      libeigen3-dev libabsl-dev libgrpc++-dev libprotobuf-dev protobuf-compiler \
      protobuf-compiler-grpc nlohmann-json3-dev zlib1g-dev libexpat1-dev libssl-dev \
      prometheus-cpp-dev \
 && rm -rf /var/lib/apt/lists/*
COPY . /src
# No .git in the build context: the commit the binaries report comes from the build argument.
ARG TRAJPRED_GIT_COMMIT=unknown
RUN cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTRAJPRED_NATIVE=OFF \
      -DTRAJPRED_BUILD_TESTS=OFF -DTRAJPRED_BUILD_BENCH=OFF \
      -DTRAJPRED_GIT_COMMIT="${TRAJPRED_GIT_COMMIT}" \
 && cmake --build /build --target trajpred-server trajpred-client \
 && strip /build/server/trajpred-server /build/client/trajpred-client

FROM debian:bookworm-slim
# Only the shared libraries the two binaries link (libgrpc++ brings gRPC, c-ares, re2, OpenSSL).
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libabsl20220623 libprometheus-cpp-pull1.0 \
      libprometheus-cpp-core1.0 libcivetweb1 zlib1g libexpat1 \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/* /var/log/apt /var/log/dpkg.log \
 && useradd --uid 10001 --user-group --no-create-home --home-dir /nonexistent \
      --shell /usr/sbin/nologin trajpred
COPY --from=build /build/server/trajpred-server /build/client/trajpred-client /usr/local/bin/
COPY models/ /opt/trajpred/models/
WORKDIR /opt/trajpred
USER 10001:10001
EXPOSE 50051 9464
STOPSIGNAL SIGTERM
# The server's default models (models/, relative to the working directory: cnn_lstm the
# default, vanilla_lstm beside it), on every interface of the container.
ENTRYPOINT ["trajpred-server"]
CMD ["--address=0.0.0.0:50051", "--metrics_address=0.0.0.0:9464"]
