#!/usr/bin/env bash
# Builds the Dockerfile with podman (no Docker engine or image registry needed) and
# runs `make test` inside the image, offline:
#   1. installs podman and friends from Debian's packages if missing (needs root);
#   2. points podman at a containers.conf with runc and explicit ulimits;
#   3. imports a debootstrapped bookworm base as localhost/bookworm-min if absent,
#      from the mirror in this machine's apt sources;
#   4. builds with the host CA bundle and, where present, the local torch wheel
#      folder mounted read-only into the build;
#   5. podman run --rm --network none IMAGE make test.
# Environment: IMAGE (default localhost/zuo-replication:test), BASE_IMAGE
# (default localhost/bookworm-min, built here when missing), WHEELS (default
# /opt/wheels), CA_BUNDLE (default /etc/ssl/certs/ca-certificates.crt),
# RUN_CMD (default "make test").
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

IMAGE=${IMAGE:-localhost/zuo-replication:test}
BASE_IMAGE=${BASE_IMAGE:-localhost/bookworm-min}
WHEELS=${WHEELS:-/opt/wheels}
CA_BUNDLE=${CA_BUNDLE:-/etc/ssl/certs/ca-certificates.crt}
read -r -a RUN_CMD <<<"${RUN_CMD:-make test}"

log() { printf '[docker-test %s] %s\n' "$(date +%H:%M:%S)" "$*"; }
t0=$SECONDS

# 1. Tools.
if ! command -v podman >/dev/null 2>&1 || ! command -v debootstrap >/dev/null 2>&1; then
    log "installing podman from Debian's packages"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
        podman buildah debootstrap runc uidmap fuse-overlayfs slirp4netns
fi

# 2. containers.conf: the default runtime (crun) and ulimits fail on these VMs.
conf_dir=$(mktemp -d)
rootfs=""
cleanup() { rm -rf "$conf_dir"; if [ -n "$rootfs" ]; then rm -rf "$rootfs"; fi; }
trap cleanup EXIT
cat >"$conf_dir/containers.conf" <<'EOF'
[containers]
default_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]

[engine]
runtime = "runc"
EOF
export CONTAINERS_CONF="$conf_dir/containers.conf"

# 3. Base image.
apt_mirror() {
    # First Debian mirror named in the apt sources (deb822 or one-line format).
    local uri=""
    if compgen -G '/etc/apt/sources.list.d/*.sources' >/dev/null; then
        uri=$(awk '/^URIs:/ && $2 !~ /security/ {print $2; exit}' /etc/apt/sources.list.d/*.sources)
    fi
    if [ -z "$uri" ] && [ -f /etc/apt/sources.list ]; then
        uri=$(awk '$1 == "deb" && $0 !~ /security/ {for (i = 2; i <= NF; i++) if ($i ~ /^[a-z]+:\/\//) {print $i; exit}}' /etc/apt/sources.list)
    fi
    echo "${uri:-http://deb.debian.org/debian}"
}
if ! podman image exists "$BASE_IMAGE"; then
    if [ "$BASE_IMAGE" != localhost/bookworm-min ]; then
        echo "base image $BASE_IMAGE not found" >&2
        exit 1
    fi
    mirror=$(apt_mirror)
    rootfs=$(mktemp -d)
    log "debootstrapping bookworm (minbase) from $mirror"
    debootstrap --variant=minbase --include=ca-certificates bookworm "$rootfs" "$mirror" >"$conf_dir/debootstrap.log" 2>&1 \
        || { tail -n 30 "$conf_dir/debootstrap.log" >&2; exit 1; }
    tar -C "$rootfs" -c . | podman import - "$BASE_IMAGE"
    rm -rf "$rootfs"
    rootfs=""
    log "imported $BASE_IMAGE"
fi

# 4. Build.
build_args=(--build-arg "BASE_IMAGE=$BASE_IMAGE")
if [ -f "$CA_BUNDLE" ]; then
    build_args+=(-v "$CA_BUNDLE:/run/host-ca.crt:ro" --build-arg PIP_CERT=/run/host-ca.crt)
fi
if compgen -G "$WHEELS/torch-*.whl" >/dev/null; then
    # The local folder holds the torch CPU wheel (the index the lock names is not reached).
    build_args+=(-v "$WHEELS:/run/wheels:ro" --build-arg PIP_FIND_LINKS=/run/wheels)
fi
log "building $IMAGE"
t_build=$SECONDS
podman build "${build_args[@]}" -t "$IMAGE" .
log "built $IMAGE in $((SECONDS - t_build)) s"

# 5. Run offline.
log "running '${RUN_CMD[*]}' in $IMAGE with --network none"
t_run=$SECONDS
podman run --rm --network none "$IMAGE" "${RUN_CMD[@]}"
log "'${RUN_CMD[*]}' passed in $((SECONDS - t_run)) s (total $((SECONDS - t0)) s)"
