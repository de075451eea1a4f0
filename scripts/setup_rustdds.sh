#!/usr/bin/env bash
# Put a patched rustdds 0.15.1 into <repo>/.deps/rustdds-0.15.1, where the workspace's
# `[patch.crates-io]` points. Idempotent: does nothing when the patched copy is present.
#
# Why: rustdds 0.15.1 serialises a DATA_FRAG submessage's inline QoS as `Option<ParameterList>`,
# which prefixes speedy's one-byte Some-tag. Every fragmented sample that carries inline QoS is
# then garbled on the wire; with ros2-client that is every service reply (and Cyclone-mapping
# request) larger than one datagram (~1.3 kB), so big CallTool payloads never arrive. The patch in
# patches/ writes the ParameterList itself. The crate comes from crates.io (checksum checked
# against Cargo.lock's); only the patch file lives in this repository.
set -euo pipefail

VERSION="0.15.1"
SHA256="42683a88b9dc025d7d45771b88d20846443b4901ec4b045ca78b8dd316ab616f"
SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO_ROOT="$(cd "${SCRIPT_DIR}/.." && pwd)"
DEPS="${REPO_ROOT}/.deps"
DEST="${DEPS}/rustdds-${VERSION}"
PATCH="${REPO_ROOT}/patches/rustdds-${VERSION}-datafrag-inline-qos.patch"
STAMP="${DEST}/.gap-patched-$(sha256sum "${PATCH}" | cut -c1-16)"

if [[ -f "${STAMP}" ]]; then
    echo "patched rustdds ${VERSION} already present" >&2
    exit 0
fi

TMP="$(mktemp -d)"
trap 'rm -rf "${TMP}"' EXIT
CRATE="${TMP}/rustdds-${VERSION}.crate"
CACHED="$(ls "${CARGO_HOME:-${HOME}/.cargo}"/registry/cache/*/rustdds-${VERSION}.crate 2>/dev/null | head -n1 || true)"
if [[ -n "${CACHED}" ]]; then
    cp "${CACHED}" "${CRATE}"
else
    curl -sSfL --retry 3 -o "${CRATE}" "https://static.crates.io/crates/rustdds/rustdds-${VERSION}.crate"
fi
echo "${SHA256}  ${CRATE}" | sha256sum -c --quiet - || {
    echo "error: rustdds-${VERSION}.crate does not match the checksum in Cargo.lock" >&2
    exit 1
}
tar xzf "${CRATE}" -C "${TMP}"
patch -d "${TMP}/rustdds-${VERSION}" -p1 --quiet < "${PATCH}"
mkdir -p "${DEPS}"
rm -rf "${DEST}"
mv "${TMP}/rustdds-${VERSION}" "${DEST}"
touch "${STAMP}"
echo "installed patched rustdds ${VERSION} into ${DEST}" >&2
