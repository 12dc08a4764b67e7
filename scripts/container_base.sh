#!/usr/bin/env bash
# Makes the local Debian 12 base image, localhost/ffsr-debian:bookworm, by debootstrap
# (--variant=minbase: the base system and nothing else; no registry needed), once per
# container cache (scripts/container_env.sh). scripts/container_image.sh builds the project's
# image on it; scripts/fresh_machine_check.sh runs the README's run command in it.
#
#   FFSR_DEBIAN_MIRROR          default http://deb.debian.org/debian
#   FFSR_DEBIAN_SECURITY_MIRROR default http://deb.debian.org/debian-security
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/container_env.sh"
cd "$ROOT"
LOCAL_BASE=localhost/ffsr-debian:bookworm
MIRROR="${FFSR_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
SECURITY="${FFSR_DEBIAN_SECURITY_MIRROR:-http://deb.debian.org/debian-security}"
log() { echo "container_base: $*" >&2; }
t0=$SECONDS

# One maker at a time per cache.
exec 8> "$FFSR_CONTAINER_CACHE/base.lock"
flock 8
podman image exists "$LOCAL_BASE" && exit 0
tarball="$FFSR_CONTAINER_CACHE/debian-bookworm-minbase.tar"
if [ ! -s "$tarball" ]; then
  command -v debootstrap >/dev/null || { log "debootstrap is missing (bash scripts/setup.sh --tests installs it)"; exit 1; }
  rootfs="$FFSR_CONTAINER_CACHE/rootfs.tmp"
  rm -rf "$rootfs"
  log "making the Debian 12 base with debootstrap ($MIRROR) ..."
  debootstrap --variant=minbase bookworm "$rootfs" "$MIRROR" > "$FFSR_CONTAINER_CACHE/debootstrap.log" 2>&1 \
    || { log "debootstrap failed; see $FFSR_CONTAINER_CACHE/debootstrap.log"; tail -n 20 "$FFSR_CONTAINER_CACHE/debootstrap.log" >&2; exit 1; }
  # The same suites as a Debian 12 host: release, updates and security.
  rm -f "$rootfs/etc/apt/sources.list"
  cat > "$rootfs/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $MIRROR
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: $SECURITY
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  # No downloaded packages or package lists in the image; no docs, like debian:*-slim.
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/cache/apt/*.bin "$rootfs"/var/lib/apt/lists/* \
         "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* "$rootfs"/usr/share/locale/*
  tar --numeric-owner -C "$rootfs" -cf "$tarball.tmp" .
  mv "$tarball.tmp" "$tarball"
  rm -rf "$rootfs"
  log "base made in $((SECONDS - t0)) s"
fi
podman import --quiet "$tarball" "$LOCAL_BASE" >/dev/null
log "base imported ($LOCAL_BASE)"
