#!/usr/bin/env bash
# Checks that every executable (and Python module) of scripts/tools.txt that a set-up must
# provide is there, and names each missing one with the package that should bring it.
#
#   bash scripts/check_tools.sh run     # the base system and scripts/packages-run.txt
#   bash scripts/check_tools.sh test    # ... and scripts/packages-test.txt
#
# It also checks the lists against each other: a tool's package must be in the package list
# of its set (or be part of the base system), so that removing a package from a list is
# caught here even on a machine that still has it installed.
set -euo pipefail
cd "$(dirname "$0")"
mode="${1:-test}"
case "$mode" in run) sets="base run" ;; test) sets="base run test" ;; *) echo "usage: $0 run|test" >&2; exit 2 ;; esac

packages() { sed -e 's/#.*//' "$@" | awk 'NF {print $1}'; }
listed_run="$(packages packages-run.txt)"
listed_test="$(packages packages-test.txt)"

missing=0 checked=0
while read -r tool package set _; do
  case "$tool" in ''|'#'*) continue ;; esac
  case " $sets " in *" $set "*) ;; *) continue ;; esac
  checked=$((checked + 1))
  case "$set" in
    run) grep -qxF "$package" <<<"$listed_run" ||
           { echo "check_tools: $tool needs package $package, which scripts/packages-run.txt does not list" >&2; missing=$((missing + 1)); continue; } ;;
    test) grep -qxF "$package" <<<"$listed_run"$'\n'"$listed_test" ||
           { echo "check_tools: $tool needs package $package, which scripts/packages-test.txt does not list" >&2; missing=$((missing + 1)); continue; } ;;
  esac
  case "$tool" in
    py:*) /usr/bin/python3 -c "import ${tool#py:}" 2>/dev/null && ok=1 || ok=0 ;;  # Debian's python3, which the package serves
    /*) [ -e "$tool" ] && ok=1 || ok=0 ;;
    *) command -v "$tool" >/dev/null 2>&1 && ok=1 || ok=0 ;;
  esac
  if [ "$ok" = 0 ]; then
    echo "check_tools: missing $tool (package $package, $set set)" >&2
    missing=$((missing + 1))
  fi
done < tools.txt
if [ "$missing" -gt 0 ]; then
  echo "check_tools: $missing of $checked tools missing for '$mode' (bash scripts/setup.sh$([ "$mode" = test ] && echo ' --tests') installs them)" >&2
  exit 1
fi
echo "check_tools: all $checked tools for '$mode' present"
