#!/usr/bin/env bash
# Rewrites the results table in README.md from the published folders its opening marker names
# (`<!-- walker table DIR... -->` up to `<!-- end of walker table -->`), with `walker table`.
# tests/it/cli_verify/published.rs fails when the README's table and the folders' summary.json differ.
#
#   bash scripts/readme_table.sh            # uses target/release/walker (cargo builds it)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
marker=$(grep -m1 -o '<!-- walker table [^>]*-->' README.md) || { echo "readme_table.sh: README.md has no '<!-- walker table DIR... -->' marker" >&2; exit 2; }
grep -q '^<!-- end of walker table -->$' README.md || { echo "readme_table.sh: README.md has no '<!-- end of walker table -->' line" >&2; exit 2; }
read -r -a dirs <<< "$(sed -e 's/^<!-- walker table //' -e 's/ *-->$//' <<< "$marker")"
table=$(mktemp)
trap 'rm -f "$table" README.md.new' EXIT
target/release/walker table "${dirs[@]}" > "$table"
awk -v table="$table" '
  index($0, "<!-- walker table ") == 1 { print; while ((getline line < table) > 0) print line; skip = 1; next }
  $0 == "<!-- end of walker table -->" { skip = 0 }
  !skip { print }
' README.md > README.md.new
mv README.md.new README.md
echo "readme_table.sh: README.md's table rewritten from ${dirs[*]}"
