#!/usr/bin/env bash
# scripts/check-pointers.py, run on a small repository made here: it passes a tree
# whose pointers all resolve, and fails, naming the file and line, on each kind of
# pointer it exists to catch (an outside specification, an issue number, a docs
# page or section that is not there). Then it runs on this repository itself.
#
#   bash tests/check_pointers_test.sh SOURCE_DIR
set -euo pipefail
src=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failed=0
fail() { echo "FAIL: $*"; failed=1; }

repo=$work/repo
mkdir -p "$repo/scripts" "$repo/src"
cp "$src/scripts/check-pointers.py" "$repo/scripts/"
cd "$repo"
git init -q .
# Spelled in parts, since the repository's own check reads this file too.
d=do; d+=cs spec=SP; spec+=EC word=iss; word+=ue shared=sha; shared+=red
mkdir $d
cat >$d/spec.md <<'EOF'
# The index

## Frames and geometry

## The paper's `simulation` (§8)

## Frames and geometry

See [the other page](other.md#a-section) and [here](#frames-and-geometry-1).
EOF
printf '# Other\n\n## A section\n\n```\n## not a heading\n```\n' >$d/other.md
cat >src/good.cc <<EOF
// The frames: $d/spec.md#frames-and-geometry; the simulation:
// $d/spec.md#the-papers-simulation-8, the page: $d/other.md.
EOF
git add -A
python3 scripts/check-pointers.py || fail "a tree whose pointers all resolve was refused"

# Each bad line, and what the message must say about it.
check_bad() {  # line message
  printf '%s\n' "$1" >src/bad.cc
  git add src/bad.cc
  local out
  if out=$(python3 scripts/check-pointers.py 2>&1); then
    fail "accepted: $1"
  elif ! grep -qF -- "src/bad.cc:1: $2" <<<"$out"; then
    fail "for '$1' expected 'src/bad.cc:1: $2', got: $out"
  fi
}
check_bad "// see ../$shared/$spec.md" "'../$shared' points at a path outside"
check_bad "// the model of $spec §2" "'$spec' points at the outside specification"
check_bad "// ($word 12)" "'$word 1' points at an issue number"
check_bad "// I${word:1} #7 found it" "'I${word:1} #7' points at an issue number"
check_bad "// $d/missing.md" "$d/missing.md does not exist"
check_bad "// $d/spec.md#frames" "$d/spec.md has no section '#frames'"
check_bad "// $d/other.md#not-a-heading" "$d/other.md has no section '#not-a-heading'"
git rm -q --cached src/bad.cc

printf 'A [broken link](nowhere.md) and [a bad anchor](#nope).\n' >>$d/other.md
git add $d/other.md
out=$(python3 scripts/check-pointers.py 2>&1) && fail "broken links between docs pages were accepted"
grep -qF "$d/other.md:8: $d/nowhere.md does not exist" <<<"$out" ||
  fail "no message for the missing page: $out"
grep -qF "$d/other.md:8: $d/other.md has no section '#nope'" <<<"$out" ||
  fail "no message for the missing anchor: $out"

# And this repository as it is (a source tree without git has no list of files).
if git -C "$src" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  python3 "$src/scripts/check-pointers.py" || fail "the repository's own pointers (above)"
fi
((failed == 0)) && echo "pointers ok"
exit $failed
