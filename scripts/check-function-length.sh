#!/usr/bin/env bash
# Fails when a C++ function outside tests/ is longer than 60 lines.
#
#   bash scripts/check-function-length.sh            # every folder
#   bash scripts/check-function-length.sh calib cli  # these folders only
#   VERBOSE=1 bash scripts/check-function-length.sh  # the allowed ones too
#
# Lists each offender as FILE:LINE NAME LENGTH (lines from the line that names the
# function to its closing brace) and exits 1 when there is one. The measure is a
# brace-matching heuristic over the source with comments, strings and character
# literals blanked: a function is a brace block opened at namespace or class scope
# after a parameter list; lambdas and local classes count in the function that
# holds them. Declarative tables (a function that only returns a list of rows,
# as formats/key_table.h's key tables) may be long: they are listed in ALLOW
# below, each with why. Nothing else belongs there.
set -euo pipefail
cd "$(dirname "$0")/.."
readonly MAX=60

# FILE:NAME  why it may exceed MAX (a declarative table only).
ALLOW=(
  "formats/scenario_toml.cc:ScenarioKeys  the scenario's key table: one row per key"
  "daemon/config.cc:DeviceKeys  the daemon's device key table: one row per key"
)
# Offenders not yet split, listed so that the check can run in check-format.sh
# now and fail on any new one; each is to be split by meaning, then removed from
# here. Nothing is to be added.
REMAINING=(
  "bench/csv_bench.cc:ParsePostureCsvBaseline  the old CSV parser, kept as the bench's baseline"
)
ALLOW+=("${REMAINING[@]}")

folders=("$@")
if ((${#folders[@]} == 0)); then
  folders=(common calib locate sim formats drivers rig capture daemon report cli bench)
fi
mapfile -t files < <(git ls-files -- "${folders[@]/%//*.cc}" "${folders[@]/%//*.h}" |
  grep -v '^tests/' || true)
((${#files[@]})) || exit 0

python3 - "$MAX" "${#ALLOW[@]}" "${ALLOW[@]}" "${files[@]}" <<'EOF'
import os
import re
import sys

limit = int(sys.argv[1])
n_allow = int(sys.argv[2])
allow = {}
for entry in sys.argv[3:3 + n_allow]:
    key, _, why = entry.partition("  ")
    if not why.strip():
        sys.exit(f"check-function-length: allow-list entry '{entry}' says not why")
    allow[key.strip()] = why.strip()
files = sys.argv[3 + n_allow:]
verbose = os.environ.get("VERBOSE") == "1"


def blank(text):
    """Comments, strings and char literals become spaces; newlines are kept."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == 'R' and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == '_')):
            k = text.find("(", i)
            delim = ")" + text[i + 2:k] + '"'
            j = text.find(delim, k)
            j = n if j < 0 else j + len(delim)
            out.append('""' + re.sub(r"[^\n]", " ", text[i + 2:j]))
            i = j
        elif c == '"' or (c == "'" and not (i > 0 and text[i - 1].isalnum())):
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (j - i - 1) + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b")
CONTROL = re.compile(r"\b(if|for|while|switch|catch|do|else|return)\b")


def header_name(head):
    """The function's name in a header (text before its body), or None."""
    h = re.sub(r"\s+", " ", head).strip()
    if not h or "(" not in h or h.startswith("#"):
        return None
    # Text before the parameter list's opening paren, at template-angle depth 0.
    depth, cut = 0, -1
    for k, ch in enumerate(h):
        if ch == "(":
            if depth == 0:
                cut = k
                break
            depth += 1
        elif ch == "<":
            depth += 0  # angle brackets do not nest parens here
    if cut < 0:
        return None
    before = h[:cut]
    if "=" in before.replace("operator=", "").replace("operator==", "") and "operator" not in before:
        return None  # a variable with an initializer: a table or a lambda
    if CONTROL.search(before) or SCOPE.match(before.split(" ")[-1] if before else ""):
        return None
    m = re.search(r"((?:~?[A-Za-z_]\w*(?:<[^()]*>)?::)*(?:operator\s*\S+|~?[A-Za-z_]\w*))\s*$", before)
    return m.group(1) if m else None


offenders = []
for path in files:
    try:
        text = blank(open(path, encoding="utf-8").read())
    except (OSError, UnicodeDecodeError):
        continue
    stack = []  # "scope" (namespace, class, extern) or "other"
    stmt_start = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in ";}":
            if c == "}" and stack:
                stack.pop()
            stmt_start = i + 1
        elif c == "{":
            head = text[stmt_start:i]
            at_scope = all(s == "scope" for s in stack)
            name = header_name(head) if at_scope else None
            if at_scope and name is None and SCOPE.search(re.sub(r"<[^<>]*>", "", head)) is None \
                    and not re.search(r'extern\s+""\s*$', head):
                # A brace initializer inside a header (ctor init list x_{...}).
                m = re.search(r"\)\s*(?:const\s*)?(?:noexcept\s*)?:\s", head)
                if m and re.search(r"[\w>]\s*$", head):
                    name = header_name(head[:m.start() + 1])
                    if name:
                        # Skip the member's brace, keep scanning the same header.
                        depth, j = 1, i + 1
                        while j < n and depth:
                            depth += {"{": 1, "}": -1}.get(text[j], 0)
                            j += 1
                        i = j
                        continue
            if name:
                # Skip to the body's closing brace; a lambda in the body is part of it.
                depth, j = 1, i + 1
                while j < n and depth:
                    depth += {"{": 1, "}": -1}.get(text[j], 0)
                    j += 1
                first = stmt_start + len(head) - len(head.lstrip())
                line = text.count("\n", 0, first) + 1
                length = text.count("\n", first, j) + 1
                if length > limit:
                    offenders.append((path, line, name, length))
                i = j
                stmt_start = j
                continue
            is_scope = SCOPE.search(head) is not None or re.search(r'extern\s+""\s*$', head)
            stack.append("scope" if is_scope and at_scope else "other")
            stmt_start = i + 1
        i += 1

bad = 0
for path, line, name, length in offenders:
    key = f"{path}:{name}"
    if key in allow:
        if verbose:
            print(f"{path}:{line} {name} {length} (allowed: {allow[key]})")
        continue
    print(f"{path}:{line} {name} {length}")
    bad += 1
if bad:
    print(f"check-function-length: {bad} function(s) over {limit} lines", file=sys.stderr)
    sys.exit(1)
EOF
