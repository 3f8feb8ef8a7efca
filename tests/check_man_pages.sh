#!/usr/bin/env bash
# The generated manual pages hold every option of tensorcal and tensorcald (as
# their own --help lists them, subcommand by subcommand) and every key of the
# daemon's config (config/tensorcal.toml, which config_test holds to the key
# table), and man renders each of them without a warning.
#
#   bash tests/check_man_pages.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1 src=$2
pages=$build/packaging/man
failed=0
fail() { echo "$*"; failed=1; }

# The page's text without roff's escapes: \- is -, no font changes.
plain() { sed 's/\\-/-/g; s/\\f[BIRP]//g; s/\\&//g; s/\\e/\\/g' "$1"; }
# The part of a page from the heading ".SS "TITLE"" (or ".SH TITLE") to the next.
part() {
  plain "$1" | awk -v t="$2" '/^\.S[SH] / { h = $0; sub(/^\.S[SH] "?/, "", h); sub(/"$/, "", h); on = (h == t); next } on'
}
# The option names --help lists: "-h,--help" and "--out TEXT" give -h, --help, --out.
options() { "$@" --help | awk '/^ +-/ { print $1 }' | tr ',' '\n' | grep -E '^-'; }
# Every option of a command must be a term (.TP line) of its part of the page.
check_command() {  # page title command...
  local page=$1 title=$2 o
  shift 2
  local terms
  terms=$(part "$page" "$title" | awk 'prev == ".TP" { print } { prev = $0 }' | tr ', ' '\n\n')
  for o in $(options "$@"); do
    grep -qxF -- "$o" <<<"$terms" || fail "$(basename "$page"): $title has no $o"
  done
}

tensorcal=$build/cli/tensorcal tensorcald=$build/daemon/tensorcald
check_command "$pages/tensorcal.1" OPTIONS "$tensorcal"
subs=$("$tensorcal" --help | awk '/^Subcommands:/ { on = 1; next } on && /^  [a-z]/ { print $1 }')
[[ -n "$subs" ]] || fail "tensorcal --help lists no subcommand"
for s in $subs; do check_command "$pages/tensorcal.1" "tensorcal $s" "$tensorcal" "$s"; done
check_command "$pages/tensorcald.8" OPTIONS "$tensorcald"

# Each key of the documented config, as table.key, is a term of tensorcal.toml(5).
keys=$(awk '/^\[[a-z_.]+\]/ { s = substr($1, 2, length($1) - 2); next }
            /^[a-z_0-9]+ *=/ { print s "." $1 }' "$src/config/tensorcal.toml")
(($(wc -l <<<"$keys") > 50)) || fail "too few keys read from config/tensorcal.toml"
terms=$(plain "$pages/tensorcal.toml.5" | awk 'prev == ".TP" { print $1 } { prev = $0 }')
for k in $keys; do grep -qxF -- "$k" <<<"$terms" || fail "tensorcal.toml.5 has no key $k"; done

for p in tensorcal.1 tensorcald.8 tensorcal.toml.5; do
  warnings=$(man --warnings -l -Tutf8 "$pages/$p" 2>&1 >/dev/null)
  [[ -z "$warnings" ]] || fail "man --warnings $p: $warnings"
done
((failed == 0)) && echo "man pages ok: $(wc -w <<<"$subs") subcommands, $(wc -l <<<"$keys") keys"
exit $failed
