"""The documentation: the MkDocs site builds in strict mode, the README stays short and its links resolve."""

from __future__ import annotations

import html
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest
import yaml

from conftest import REPO_ROOT

DOCS = REPO_ROOT / "docs"
README = REPO_ROOT / "README.md"
README_MAX_BYTES = 15_000
REFERENCE_MAX_BYTES = 12_000  # a reference page fits a few screens
SETUP_COMMAND = re.compile(r"pip install -r requirements\.lock && pip install --no-deps -e \.(?=\s|$)")
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _nav_pages(nav: list) -> list[str]:
    pages = []
    for entry in nav:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        pages.extend(_nav_pages(value) if isinstance(value, list) else [value])
    return pages


def _slug(heading: str) -> str:
    """The anchor Python-Markdown's ``toc`` extension gives a heading (its default ``slugify``)."""
    text = unicodedata.normalize("NFKD", heading).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _anchors(markdown_file: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", markdown_file.read_text(encoding="utf-8"), flags=re.S)
    return {_slug(re.sub(r"`", "", m.group(1))) for m in re.finditer(r"^#+\s+(.*?)\s*#*$", text, flags=re.M)}


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site as `mkdocs build --strict` writes it (built once for the tests of this module)."""
    # Part of the default suite on purpose (CI installs the docs extra): a missing tool fails, not skips.
    missing = [m for m in ("mkdocs", "material", "mkdocstrings_handlers") if importlib.util.find_spec(m) is None]
    assert not missing, f'{missing} not installed: the set-up command installs them (pip install -r requirements.lock)'
    out = tmp_path_factory.mktemp("docs") / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(REPO_ROOT / "mkdocs.yml"),
           "--site-dir", str(out)]
    proc = subprocess.run(cmd, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    return out


def test_mkdocs_build_strict(site: Path) -> None:
    for page in ("index.html", "api/evaluation/index.html", "api/enhancers/index.html"):
        assert (site / page).is_file(), page
    # The API pages are generated from the docstrings, not empty shells.
    assert "evaluate_folder" in (site / "api/evaluation/index.html").read_text(encoding="utf-8")
    # Every page works offline: no script, stylesheet or font from the web; KaTeX is served by the site.
    for page in site.rglob("*.html"):
        html = page.read_text(encoding="utf-8")
        remote = re.findall(r'<(?:script|link)[^>]*(?:src|href)="(?:https?:)?//[^"]*"', html)
        assert not remote, f"{page.relative_to(site)} loads {remote}"
    index = (site / "index.html").read_text(encoding="utf-8")
    for asset in ("assets/katex/katex.min.js", "assets/katex/katex.min.css", "assets/math.js"):
        assert asset in index and (site / asset).is_file(), asset
    css = (site / "assets/katex/katex.min.css").read_text(encoding="utf-8")
    for font in re.findall(r"url\(([^)]+)\)", css):
        assert (site / "assets/katex" / font).is_file(), f"katex.min.css names {font}, which the site lacks"


MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)
RENDER = """
const katex = require(process.argv[1]);
const items = JSON.parse(require("fs").readFileSync(0, "utf8"));
const bad = [];
for (const [page, tex, display] of items) {
  try { katex.renderToString(tex, {displayMode: display, throwOnError: true}); }
  catch (e) { bad.push(page + ": " + tex + " -> " + e.message); }
}
console.log(JSON.stringify(bad));
"""


def test_every_equation_renders_with_the_sites_katex(site: Path) -> None:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (Debian's nodejs): it runs the site's KaTeX on every equation")
    items = []
    for page in sorted(site.rglob("*.html")):
        for tag, body in MATH.findall(page.read_text(encoding="utf-8")):
            tex = re.sub(r"^\\[([]|\\[)\]]$", "", html.unescape(body).strip())
            items.append((page.relative_to(site).as_posix(), tex, tag == "div"))
    assert len(items) >= 40, f"only {len(items)} equations on the site"
    proc = subprocess.run([node, "-e", RENDER, str(site / "assets/katex/katex.min.js")], input=json.dumps(items),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == [], "equations KaTeX cannot render"


def test_every_docs_page_is_in_the_nav() -> None:
    config = yaml.safe_load((REPO_ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    in_nav = set(_nav_pages(config["nav"]))
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert pages - in_nav == set(), "pages missing from mkdocs.yml's nav"
    assert in_nav - pages == set(), "nav entries without a page"


def test_reference_pages_fit_a_few_screens() -> None:
    sizes = {p.name: len(p.read_bytes()) for p in (DOCS / "reference").glob("*.md")}
    assert len(sizes) >= 10, sorted(sizes)
    too_long = {name: size for name, size in sizes.items() if size > REFERENCE_MAX_BYTES}
    assert not too_long, f"reference pages over {REFERENCE_MAX_BYTES} bytes (split them): {too_long}"


def test_readme_is_short_and_its_links_resolve() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.encode("utf-8")) <= README_MAX_BYTES
    for target in LINK.findall(text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        target_file = REPO_ROOT / path if path else README  # "#heading": a heading of the README itself
        assert target_file.exists(), f"README links to missing {path}"
        if anchor:
            assert anchor in _anchors(target_file), f"README links to missing heading {target}"


def test_readme_setup_command_is_what_ci_runs() -> None:
    readme = SETUP_COMMAND.findall(README.read_text(encoding="utf-8"))
    ci = SETUP_COMMAND.findall((REPO_ROOT / ".ci" / "run").read_text(encoding="utf-8"))
    assert readme and ci, "set-up command not found in README.md or .ci/run"
    assert set(readme) == set(ci), f"README installs {readme}, .ci/run installs {ci}"


README_SECTIONS = ("Set-up", "Quick start", "Tests", "Results of the embedded default", "Real data: the paper's tables",
                   "Sweeps and comparing runs", "Scaling out", "Documentation", "Project layout")


def test_readme_has_its_sections_and_says_how_to_serve_the_docs() -> None:
    text = README.read_text(encoding="utf-8")
    headings = re.findall(r"^## (.+?)\s*$", text, flags=re.M)
    assert [h for h in headings if h in README_SECTIONS] == list(README_SECTIONS), headings
    assert 'pip install -e ".[docs]"' in text and "mkdocs serve" in text
    for table in ("table1", "table2", "table3", "table4"):
        assert f"tae compose --pipeline pipelines/{table}" in text, f"no command for {table}"
