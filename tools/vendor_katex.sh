#!/usr/bin/env bash
# Copies a pinned KaTeX release from the npm registry into docs/assets/katex/, so the docs site
# renders its equations with no network (KaTeX is MIT-licensed; its LICENSE is copied with it).
# Kept: katex.min.js, katex.min.css and the woff2 fonts; the stylesheet's @font-face rules are
# cut to their woff2 source (every current browser reads woff2), so it names no file left out.
# Usage: tools/vendor_katex.sh [VERSION]   (needs npm; run from anywhere)
set -euo pipefail
version="${1:-0.19.1}"
repo="$(cd "$(dirname "$0")/.." && pwd)"
dest="$repo/docs/assets/katex"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
(cd "$work" && npm pack --silent "katex@$version" >/dev/null && tar xzf "katex-$version.tgz")
rm -rf "$dest"
mkdir -p "$dest/fonts"
cp "$work/package/dist/katex.min.js" "$work/package/LICENSE" "$dest/"
cp "$work"/package/dist/fonts/*.woff2 "$dest/fonts/"
python3 - "$work/package/dist/katex.min.css" "$dest/katex.min.css" <<'PY'
import re, sys
css = open(sys.argv[1], encoding="utf-8").read()
trimmed = re.sub(r'(url\([^)]*\.woff2\) format\("woff2"\))(,url\([^)]*\) format\("[a-z]+"\))+', r"\1", css)
assert "woff\")" not in trimmed and "truetype" not in trimmed, "unexpected @font-face layout"
open(sys.argv[2], "w", encoding="utf-8").write(trimmed)
PY
echo "$version" > "$dest/VERSION"
du -sh "$dest"
