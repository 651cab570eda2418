#!/usr/bin/env bash
# Installs environment.lock as a stranger's machine would, and imports the package:
#   usage: scripts/install-check.sh LOCK WHEEL_DIR PYTHON
# - pip runs with no configuration (PIP_CONFIG_FILE=/dev/null, every PIP_* variable unset but
#   PIP_CERT, a fresh cache), so it sees PyPI and the indexes the lock names, nothing else: no local wheel
#   folder, no local mirror, no constraint file;
# - where WHEEL_DIR holds the locked torch wheel (found by its sha256), the PyTorch CPU index the
#   lock names is stood in for by a PEP 503 index served on 127.0.0.1 that holds that wheel alone
#   (the developers' machines cannot reach the real one); elsewhere the real index is used;
# - the install uses --require-hashes, so it fails if any locked file is not found by its hash;
# - then the fresh venv imports replication (from this checkout) and torch, and prints versions.
# Exit status: 0 if all of it worked, 1 otherwise.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
LOCK=${1:-environment.lock}
WHEELS=${2:-/opt/wheels}
PY=${3:-python3}
log() { printf '[install-check %s] %s\n' "$(date +%H:%M:%S)" "$*"; }

index=$(sed -n 's/^--extra-index-url //p' "$LOCK")
[ -n "$index" ] || { echo "install-check: $LOCK names no --extra-index-url (the torch CPU index); run make lock" >&2; exit 1; }
torch_pin=$(grep -m1 '^torch==' "$LOCK" | sed 's/ .*//')
torch_hash=$(grep -A1 '^torch==' "$LOCK" | sed -n 's/.*--hash=sha256:\([0-9a-f]*\).*/\1/p' | head -1)
[ -n "$torch_hash" ] || { echo "install-check: no hash for torch in $LOCK" >&2; exit 1; }

tmp=$(mktemp -d)
server=""
cleanup() { if [ -n "$server" ]; then kill "$server" 2>/dev/null || true; fi; rm -rf "$tmp"; }
trap cleanup EXIT

wheel=""
for f in "$WHEELS"/torch-*.whl; do
    [ -f "$f" ] || continue
    if [ "$(sha256sum "$f" | cut -d' ' -f1)" = "$torch_hash" ]; then wheel=$f; break; fi
done
cp "$LOCK" "$tmp/lock"
if [ -n "$wheel" ]; then
    name=$(basename "$wheel")
    mkdir -p "$tmp/index/simple/torch" "$tmp/index/files"
    ln -s "$wheel" "$tmp/index/files/$name"
    printf '<!DOCTYPE html><html><body><a href="../../files/%s#sha256=%s">%s</a></body></html>\n' \
        "$name" "$torch_hash" "$name" >"$tmp/index/simple/torch/index.html"
    printf '<!DOCTYPE html><html><body><a href="torch/">torch</a></body></html>\n' >"$tmp/index/simple/index.html"
    port=$("$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    "$PY" -m http.server --bind 127.0.0.1 --directory "$tmp/index" "$port" >"$tmp/server.log" 2>&1 &
    server=$!
    for _ in $(seq 50); do
        "$PY" -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$port/simple/')" 2>/dev/null && break
        sleep 0.1
    done
    stand_in="http://127.0.0.1:$port/simple"
    sed -i "s|^--extra-index-url .*|--extra-index-url $stand_in|" "$tmp/lock"
    log "$torch_pin from a stand-in for $index ($stand_in, holding only $name); everything else from PyPI"
else
    log "$torch_pin from $index (no wheel with the locked hash in $WHEELS); everything else from PyPI"
fi

log "creating a fresh venv with $PY ($("$PY" --version 2>&1))"
"$PY" -m venv "$tmp/venv"
t0=$SECONDS
# A clean environment: no PIP_* variable, no pip configuration file, an empty cache. The one
# thing kept is the network's CA bundle (PIP_CERT), where a proxy that re-signs HTTPS needs it:
# that is the network's setup, not a source of packages.
cert=()
if [ -n "${PIP_CERT:-}" ]; then cert=(PIP_CERT="$PIP_CERT"); fi
env -i PATH="$tmp/venv/bin:/usr/bin:/bin" HOME="$tmp" PIP_CONFIG_FILE=/dev/null PIP_CACHE_DIR="$tmp/cache" \
    PIP_DISABLE_PIP_VERSION_CHECK=1 "${cert[@]}" \
    "$tmp/venv/bin/python" -m pip install --quiet --require-hashes -r "$tmp/lock"
log "installed every locked file by its hash in $((SECONDS - t0)) s"
env -i PATH="$tmp/venv/bin:/usr/bin:/bin" HOME="$tmp" PYTHONPATH="$PWD" OMP_NUM_THREADS=1 \
    "$tmp/venv/bin/python" -c '
import torch, numpy, replication
from replication.env import parallel_env
env = parallel_env()
env.reset(seed=0)
print(f"imported replication from {replication.__file__}; torch {torch.__version__}, numpy {numpy.__version__}; the env resets")'
log "install check passed"
