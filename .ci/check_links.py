"""Every internal link of the built HTML site resolves (the docs' internal link check).

A relative ``href`` must name a file of the site and, with a ``#fragment``, an element of that
file with that ``id``: the "[source]" links of viewcode, the API cross-references, the gallery's
and the pages' own. External links are not followed (there may be no network). Usage:
``python .ci/check_links.py docs/_build/html``; exits 1 and lists what is broken.
"""

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.links = set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.ids.update(attrs[k] for k in ("id", "name") if attrs.get(k))
        if tag == "a" and attrs.get("href"):
            self.links.append(attrs["href"])


def _parse(path):
    page = _Page()
    page.feed(path.read_text(encoding="utf-8", errors="replace"))
    return page


def broken_links(root):
    root = Path(root).resolve()
    pages = {path: _parse(path) for path in root.rglob("*.html")}
    broken = []
    for path, page in pages.items():
        for href in page.links:
            url = urlsplit(href)
            if url.scheme or url.netloc or href.startswith(("mailto:", "javascript:")):
                continue
            target = (path.parent / unquote(url.path)).resolve() if url.path else path
            if target.is_dir():
                target = target / "index.html"
            where = f"{path.relative_to(root)}: {href}"
            if not target.is_file():
                broken.append(f"{where} (no such file)")
            elif url.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(url.fragment) not in ids:
                    broken.append(f"{where} (no anchor #{url.fragment})")
    return len(pages), broken


if __name__ == "__main__":
    n_pages, broken = broken_links(sys.argv[1])
    if broken:
        print("\n".join(sorted(set(broken))))
        sys.exit(f"{len(set(broken))} broken internal links in {n_pages} pages")
    print(f"internal links: {n_pages} pages, none broken")
