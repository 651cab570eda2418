# The archive in a container, installed by the same `make venv` that `make test` uses.
#
#   docker build -t maddpg-deception .
#   docker run --rm --network none maddpg-deception                 # make replicate
#   docker run --rm --network none maddpg-deception make test
#   docker run --rm --network none -v "$PWD/runs:/replication/runs" maddpg-deception make replicate QUICK=1
#
# Debian bookworm's python3 is 3.11.2, the version environment.lock is compiled for.
# Without a registry, scripts/docker-test.sh builds it with podman on a
# debootstrapped base (--build-arg BASE_IMAGE=localhost/bookworm-min).
ARG BASE_IMAGE=debian:bookworm-slim
FROM ${BASE_IMAGE}

# Where pip finds the CPU build of torch (torch==2.13.0+cpu in the lock): by default
# the PyTorch CPU index; or a folder holding the wheel (PIP_FIND_LINKS, mounted with
# `build -v`). PIP_CERT: a CA bundle for HTTPS behind an intercepting proxy.
# The lock pins every file by sha256, whichever index serves it.
ARG PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu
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
RUN make deps

COPY . .
RUN make venv

CMD ["make", "replicate"]
