# The archive in a container (image zuo-replication), installed by the same
# `make venv` that `make test` uses. WORKDIR is /replication; mount data/ and
# results/ to keep what a run writes:
#
#   docker build -t zuo-replication .
#   docker run --rm --network none -v "$PWD/data:/replication/data" \
#       -v "$PWD/results:/replication/results" zuo-replication          # make replicate
#   docker run --rm --network none zuo-replication make test
#   mkdir -p scratch/quick && docker run --rm --network none \
#       -v "$PWD/scratch/quick:/replication/scratch/quick" zuo-replication make replicate QUICK=1
#
# linux/amd64 only: environment.lock holds one torch wheel, the CPU build for
# cp311 manylinux x86_64 (README, "Platforms"). On arm64 hosts build and run with
# --platform linux/amd64 (under emulation, slower).
#
# Debian bookworm's python3 is 3.11.2, the version environment.lock is compiled for.
# The base is pinned by the digest of its multi-platform index (debian:bookworm-slim
# of 2026-08-03). Without a registry, scripts/docker-test.sh builds it with podman
# on a debootstrapped base (--build-arg BASE_IMAGE=localhost/bookworm-min).
ARG BASE_IMAGE=debian:bookworm-slim@sha256:abd67ffcfa541b485a3dff59865ab629aa048a6c613e639d36e7456b0b229241
FROM ${BASE_IMAGE}

LABEL org.opencontainers.image.title="zuo-replication" \
      org.opencontainers.image.description="Replication archive: deception tactics with MADDPG (Zuo)" \
      org.opencontainers.image.licenses="MIT"

# Where pip finds the CPU build of torch (torch==2.13.0+cpu): the index that
# environment.lock names (its --extra-index-url line), or, offline, a folder holding the
# wheel (PIP_FIND_LINKS, mounted with `build -v`). PIP_CERT: a CA bundle for HTTPS behind
# an intercepting proxy. The lock pins every file by sha256, whichever index serves it.
ARG PIP_FIND_LINKS
ARG PIP_CERT

ENV OMP_NUM_THREADS=1 \
    MKL_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 \
    MPLBACKEND=Agg \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# Debian's versions are fixed by the base image's release; pinning them here would
# break the build at each point release, when the old packages leave the mirror.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates git make python3 python3-venv \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /replication

# Third-party packages first, so that a change to the code reuses this layer.
COPY Makefile environment.lock pyproject.toml ./
RUN make deps build/tools/bin/cffconvert

COPY . .
RUN make venv

CMD ["make", "replicate"]
