#!/usr/bin/env bash
# `toda version` names the commit the binary was built from; an unknown
# command says so (exit 109, CLI11's code for extra arguments) with the
# closest known command, instead of CLI11's "A subcommand is required";
# `toda completion bash` completes commands, nested commands and options.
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
# Shell completion from the command tree: commands, nested commands, options.
comp() {
  bash -c 'source <("$0" completion bash); COMP_WORDS=("${@:1}"); COMP_CWORD=$((${#COMP_WORDS[@]} - 1));
           COMPREPLY=(); _toda; echo "${COMPREPLY[*]}"' "$TODA" "$@"
}
[[ "$(comp toda sub)" == "submit" ]] || fail "completion of 'toda sub': '$(comp toda sub)'"
[[ " $(comp toda "") " == *" describe "* && " $(comp toda "") " != *" trainer "* ]] ||
  fail "completion of 'toda ': '$(comp toda "")'"
[[ "$(comp toda plot cu)" == "curve" ]] || fail "completion of 'toda plot cu': '$(comp toda plot cu)'"
[[ " $(comp toda status --u) " == *" --utc "* ]] || fail "completion of 'toda status --u': '$(comp toda status --u)'"
[[ " $(comp toda plot curve --) " == *" --log "* ]] || fail "completion of 'toda plot curve --'"
[[ "$(comp toda lo)" == "logs" ]] || fail "completion of 'toda lo': '$(comp toda lo)'"
[[ " $(comp toda re) " == *" retry "* && " $(comp toda re) " == *" resubmit "* ]] ||
  fail "completion of 'toda re': '$(comp toda re)'"
[[ " $(comp toda logs --f) " == *" --follow "* ]] || fail "completion of 'toda logs --f': '$(comp toda logs --f)'"
[[ " $(comp toda artifacts --d) " == *" --download "* ]] || fail "completion of 'toda artifacts --d'"
[[ " $(comp toda list --w) " == *" --watch "* ]] || fail "completion of 'toda list --w'"
[[ "$("$TODA" completion zsh)" == *bashcompinit* ]] || fail "toda completion zsh has no bashcompinit"
set +e
"$TODA" completion fish > /dev/null 2>&1; rc=$?
set -e
[[ $rc -ne 0 ]] || fail "toda completion fish succeeded"

"$TODA" --help > /dev/null || fail "toda --help failed"
"$TODA" status --help > /dev/null || fail "toda status --help failed"
echo "cli_basics_check: ok"
