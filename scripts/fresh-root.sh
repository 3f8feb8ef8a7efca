#!/usr/bin/env bash
# Runs commands in a pristine Debian 12 root holding a fresh clone of the commit
# under test: what a new user's machine has, so that a missing install step fails
# here instead of on theirs.
#
#   bash scripts/fresh-root.sh "bash scripts/test.sh" "bash scripts/demo.sh"
#
# The root is debootstrap --variant=minbase bookworm plus git and ca-certificates,
# nothing else. Each command runs in it as root through chroot, with a clean
# environment, in /root/tensorcal (a clone of HEAD; uncommitted changes are NOT in
# it), with proc, sys and dev mounted; they are unmounted and the root deleted
# afterwards, whatever happens. Every command runs; each one's output and exit
# status are reported, and the script exits 1 if any failed.
#
# After the commands, the Debian package is proven too: scripts/package.sh
# builds it in that root (reusing the commands' build/), then a second pristine
# root from the same base installs it from the .deb with its Depends from the
# mirror and runs scripts/package-test.sh (install, check, run the simulated
# rig, remove, purge). TENSORCAL_FRESH_PACKAGE=0 skips both.
#
# Environment:
#   TENSORCAL_FRESH_CACHE    kept between runs, outside the repository: the base
#                            tarball and apt's download cache (.deb files only;
#                            apt still resolves and installs every package anew)
#                            (default /var/cache/tensorcal-fresh-root)
#   TENSORCAL_DEBIAN_MIRROR  the Debian mirror debootstrap and apt use (default: the
#                            first bookworm mirror of this machine's apt sources)
#   TENSORCAL_FRESH_CCACHE   ccache's folder, kept between runs outside the root
#                            and mounted into it: compiled objects only, so a
#                            second run of an unchanged tree compiles little
#                            (default $TENSORCAL_FRESH_CACHE/ccache; empty: none)
#   TENSORCAL_FRESH_KEEP=1   keep the root afterwards, for a look inside
#   TENSORCAL_FRESH_PACKAGE  1 (default): build and test the Debian package after
#                            the commands; 0: do not
#   TENSORCAL_FRESH_DEB      a .deb to test in the second root instead of building
#                            one (a quick run of the package test alone)
set -uo pipefail

die() {
  echo "fresh-root: $*" >&2
  exit 2
}
((EUID == 0)) || die "needs root (debootstrap, chroot and mount do)"
command -v debootstrap >/dev/null || die "needs debootstrap: apt-get install debootstrap"
(($# > 0)) || die "usage: fresh-root.sh CMD [CMD...]"

repo=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel) || die "not in a git checkout"
commit=$(git -C "$repo" rev-parse HEAD) || die "no commit to test in $repo"
if [[ -n "$(git -C "$repo" status --porcelain --untracked-files=no)" ]]; then
  echo "fresh-root: warning: $repo has uncommitted changes; testing the commit $commit only"
fi
cache=${TENSORCAL_FRESH_CACHE:-/var/cache/tensorcal-fresh-root}
mkdir -p "$cache/apt-archives/partial" || die "cannot create the cache folder $cache"

# The host's own bookworm mirror (deb822 .sources or one-line sources.list), so that
# the root is built from where this machine's apt already reaches.
host_mirror() {
  local f
  for f in /etc/apt/sources.list.d/*.sources; do
    [[ -f $f ]] || continue
    awk 'BEGIN { RS = ""; FS = "\n" }
         /(^|\n)Suites:[^\n]*(^| )bookworm( |\n|$)/ {
           for (i = 1; i <= NF; i++) if ($i ~ /^URIs:/) { split($i, u, " "); print u[2]; exit } }' "$f"
  done
  for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
    [[ -f $f ]] || continue
    awk '$1 == "deb" { for (i = 2; i <= NF; i++) if ($i !~ /^\[/ && $i !~ /\]$/) { if ($(i + 1) == "bookworm") print $i; break } }' "$f"
  done
}
mirror=${TENSORCAL_DEBIAN_MIRROR:-$(host_mirror | head -n 1)}
[[ -n "$mirror" ]] || die "no bookworm mirror in this machine's apt sources; set TENSORCAL_DEBIAN_MIRROR"

# The pristine base, made once and kept as a tarball (keyed by mirror and package set).
include=git,ca-certificates
base="$cache/bookworm-minbase-$(echo "$mirror $include" | sha256sum | cut -c1-12).tar.gz"
make_base() {
  local tmp log
  tmp=$(mktemp -d /var/tmp/tensorcal-base.XXXXXX) || return 1
  log="$cache/debootstrap.log"
  echo "fresh-root: debootstrap minbase bookworm from $mirror (log: $log)"
  if ! debootstrap --variant=minbase --include="$include" bookworm "$tmp/root" "$mirror" >"$log" 2>&1; then
    tail -n 5 "$log" >&2
    rm -rf --one-file-system "$tmp"
    die "debootstrap could not build bookworm from $mirror: is the package mirror reachable? (see $log)"
  fi
  tar -C "$tmp/root" -czf "$base.part" . && mv "$base.part" "$base"
  local rc=$?
  rm -rf --one-file-system "$tmp"
  return $rc
}
exec 9>"$cache/lock"
flock 9
if [[ ! -s "$base" ]]; then
  make_base || die "could not write the base tarball $base"
else
  echo "fresh-root: base $base (cached)"
fi

work=$(mktemp -d /var/tmp/tensorcal-fresh.XXXXXX) || die "cannot make a work folder"
root="$work/root"
mounted=()
cleanup() {
  local m
  for ((m = ${#mounted[@]} - 1; m >= 0; m--)); do
    umount -R "${mounted[m]}" 2>/dev/null || umount -R -l "${mounted[m]}" 2>/dev/null ||
      echo "fresh-root: warning: could not unmount ${mounted[m]}" >&2
  done
  if grep -q " $work/" /proc/self/mountinfo; then
    echo "fresh-root: warning: mounts remain under $work; leaving it in place" >&2
  elif [[ "${TENSORCAL_FRESH_KEEP:-0}" == 1 ]]; then
    echo "fresh-root: kept $work"
  else
    rm -rf --one-file-system "$work"
  fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

bind() {  # bind SRC DEST: mount, and remember it for cleanup
  mount --rbind "$1" "$2" && mount --make-rslave "$2" && mounted+=("$2")
}
# A pristine root from the base at $1, with proc, sys, dev and apt's cache.
unpack_root() {
  mkdir -p "$1" && tar -C "$1" -xzf "$base" || { echo "cannot unpack $base" >&2; return 1; }
  cp -L /etc/resolv.conf "$1/etc/resolv.conf" 2>/dev/null || true
  mount -t proc proc "$1/proc" && mounted+=("$1/proc") &&
    bind /sys "$1/sys" && bind /dev "$1/dev" &&
    bind "$cache/apt-archives" "$1/var/cache/apt/archives" ||
    { echo "cannot mount proc, sys, dev or the apt cache in $1" >&2; return 1; }
}

unpack_root "$root" || die "cannot make the root $root"
ccache_dir=${TENSORCAL_FRESH_CCACHE-$cache/ccache}
if [[ -n "$ccache_dir" ]]; then
  mkdir -p "$ccache_dir" "$root/var/cache/ccache" && bind "$ccache_dir" "$root/var/cache/ccache" ||
    die "cannot mount the compiler cache $ccache_dir"
fi
git clone -q --no-local "$repo" "$root/root/tensorcal" &&
  git -C "$root/root/tensorcal" checkout -q --detach "$commit" || die "cannot clone $commit"
echo "fresh-root: $root holds a fresh clone of $commit"

names=() codes=() seconds=()
total=$#
if [[ "${TENSORCAL_FRESH_PACKAGE:-1}" == 1 ]]; then
  if [[ -n "${TENSORCAL_FRESH_DEB:-}" ]]; then total=$((total + 1)); else total=$((total + 2)); fi
fi
# run ROOT DIR CMD: CMD in DIR of ROOT, as root with a clean environment; its
# status and duration go to the summary.
run() {
  local start rc
  echo "== fresh-root [$((${#names[@]} + 1))/$total]: $3"
  start=$(date +%s)
  env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    LANG=C.UTF-8 TERM=dumb ${CI:+CI="$CI"} ${ccache_dir:+CCACHE_DIR=/var/cache/ccache} \
    chroot "$1" /bin/bash -c 'cd "$1" && eval "$2"' fresh-root "$2" "$3" </dev/null 2>&1
  rc=$?
  names+=("$3") codes+=("$rc") seconds+=($(($(date +%s) - start)))
  echo "== fresh-root [${#names[@]}/$total]: exit $rc after ${seconds[-1]} s: $3"
  return $rc
}
for cmd in "$@"; do
  run "$root" /root/tensorcal "$cmd"
done

# The package: built where the commands built, installed where nothing was.
package_step() {
  local deb=${TENSORCAL_FRESH_DEB:-}
  if [[ -z "$deb" ]]; then
    run "$root" /root/tensorcal "bash scripts/package.sh" || return 1
    deb=$(ls "$root"/root/tensorcal/dist/tensorcal_*.deb 2>/dev/null | head -n 1)
  fi
  local pkgroot=$work/package-root test="the package test in a second pristine root"
  [[ -f "$deb" ]] || { not_run "$test: no package (${deb:-none})"; return 1; }
  unpack_root "$pkgroot" || { not_run "$test: no root"; return 1; }
  mkdir -p "$pkgroot/root/package"
  cp "$deb" "$root/root/tensorcal/scripts/package-test.sh" "$pkgroot/root/package/"
  echo "fresh-root: $pkgroot is a second pristine root for $(basename "$deb")"
  run "$pkgroot" /root/package "bash package-test.sh $(basename "$deb")"
}
not_run() {  # a step that could not start still fails the run
  echo "fresh-root: $1" >&2
  names+=("$1 (not run)") codes+=(1) seconds+=(0)
}
[[ "${TENSORCAL_FRESH_PACKAGE:-1}" != 1 ]] || package_step

echo "== fresh-root: summary ($commit)"
failed=0
for i in "${!names[@]}"; do
  printf '  exit %3d  %5d s  %s\n' "${codes[i]}" "${seconds[i]}" "${names[i]}"
  ((codes[i] == 0)) || failed=1
done
exit $failed
