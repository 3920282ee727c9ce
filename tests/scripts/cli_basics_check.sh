#!/usr/bin/env bash
# `toda version` names the commit the binary was built from, and an unknown
# command says so (exit 109, CLI11's code for extra arguments) with the
# closest known command, instead of CLI11's "A subcommand is required".
#   cli_basics_check.sh TODA SOURCE_DIR
set -euo pipefail
TODA="$1"
SRC="$2"
fail() { echo "cli_basics_check: $*" >&2; exit 1; }

out="$("$TODA" version)"
echo "$out"
[[ "$out" == "toda "* ]] || fail "toda version printed '$out'"
if commit="$(git -C "$SRC" rev-parse --short=12 HEAD 2>/dev/null)"; then
  # The binary may be older than the checkout's HEAD only when a commit came
  # after the build; the build under test is of this tree.
  [[ "$out" == *"commit $commit"* ]] || fail "toda version does not name HEAD ($commit): '$out'"
fi
json="$("$TODA" version --json)"
for key in version commit build_type compiler torch cuda; do
  [[ "$json" == *"\"$key\":"* ]] || fail "toda version --json has no '$key': $json"
done

set +e
msg="$("$TODA" sybmit x.yaml 2>&1)"; rc=$?
set -e
[[ $rc -eq 109 ]] || fail "toda sybmit exited $rc, not 109"
[[ "$msg" == *"unknown command 'sybmit'"*"Did you mean 'submit'?"* ]] || fail "toda sybmit said '$msg'"
set +e
msg="$("$TODA" qqqqqqqq 2>&1)"; rc=$?
set -e
[[ $rc -eq 109 && "$msg" == *"unknown command 'qqqqqqqq'"* && "$msg" != *"Did you mean"* ]] ||
  fail "toda qqqqqqqq exited $rc and said '$msg'"
"$TODA" --help > /dev/null || fail "toda --help failed"
"$TODA" status --help > /dev/null || fail "toda status --help failed"
echo "cli_basics_check: ok"
