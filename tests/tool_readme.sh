#!/bin/sh
# README.md's C example must be tests/test_readme_example.c, verbatim (that
# test compiles and runs it).
# usage: tool_readme.sh README.md tests/test_readme_example.c
set -u
T=$(mktemp) || exit 1
trap 'rm -f "$T"' EXIT
awk '/^```c$/ { on = 1; next } on && /^```$/ { exit } on { print }' "$1" >"$T"
if cmp -s "$T" "$2"; then echo "README example == $2"; exit 0; fi
echo "FAIL: the first \`\`\`c block of $1 differs from $2:"
diff "$T" "$2"
exit 1
