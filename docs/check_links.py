"""Check that the built HTML site is self-contained.

    python docs/check_links.py docs/_build/html

Walks every ``.html`` file under the build folder and every link it makes (``href``, ``src``,
``srcset``, ``data``, ``action``, ``poster``, ``formaction``, ``<meta http-equiv="refresh">``,
and ``url(...)`` / ``@import`` in inline styles and in the site's ``.css`` files). It fails, listing
each one, on a link that

- is absolute with a scheme other than ``data:`` and ``javascript:`` (``http:``, ``https:``,
  ``file:``, ``mailto:``, ...) or protocol-relative (``//host/...``) or an absolute path (``/...``);
- leaves the build folder (``../../...``);
- points to a file that does not exist in the build folder, or to an anchor (``#id``) that the
  page it points to does not have.

Exit status 0 when every link stays inside the site, 1 otherwise, 2 for bad usage.
"""
from __future__ import annotations

import os
import re
import sys
from html.parser import HTMLParser
from urllib.parse import unquote, urlsplit

LINK_ATTRS = {"href", "src", "data", "action", "poster", "formaction", "background", "cite", "longdesc",
              "manifest", "icon", "xlink:href"}
ALLOWED_SCHEMES = {"data", "javascript"}
CSS_URL = re.compile(r"""url\(\s*(['"]?)(.*?)\1\s*\)|@import\s+(['"])(.*?)\3""", re.IGNORECASE)


class _Links(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.links = []          # (line, tag, attribute, value)
        self.anchors = set()     # the page's id and name attributes
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        line = self.getpos()[0]
        attrs = dict(attrs)
        for key in ("id", "name"):
            if attrs.get(key):
                self.anchors.add(attrs[key])
        for name, value in attrs.items():
            if value is None:
                continue
            if name in LINK_ATTRS:
                self.links.append((line, tag, name, value))
            elif name in ("srcset", "imagesrcset"):
                for candidate in value.split(","):
                    url = candidate.strip().split(" ")[0]
                    if url:
                        self.links.append((line, tag, name, url))
            elif name == "style":
                self.links += [(line, tag, "style", u) for u in css_urls(value)]
            elif name == "content" and tag == "meta" and (attrs.get("http-equiv") or "").lower() == "refresh":
                m = re.search(r"url\s*=\s*(\S+)", value, re.IGNORECASE)
                if m:
                    self.links.append((line, tag, "content", m.group(1).strip("'\"")))
        if tag == "style":
            self._in_style = True

    def handle_endtag(self, tag):
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.links += [(self.getpos()[0], "style", "css", u) for u in css_urls(data)]


def css_urls(text):
    return [m.group(2) if m.group(2) is not None else m.group(4) for m in CSS_URL.finditer(text)]


def anchors_of(path, cache={}):  # noqa: B006  (a cache shared by the calls of one run)
    """The ids and names of the HTML page ``path``."""
    if path not in cache:
        parser = _Links()
        with open(path, encoding="utf-8", errors="replace") as fh:
            parser.feed(fh.read())
        parser.close()
        cache[path] = parser.anchors
    return cache[path]


def problem(root, page, value):
    """Why the link ``value`` on ``page`` (a path under ``root``) leaves the site, or None."""
    value = value.strip()
    if not value:
        return None
    if value.startswith("#"):
        frag = unquote(value[1:])
        if frag and page.endswith(".html") and frag not in anchors_of(page):
            return f"no anchor #{frag} on this page"
        return None
    parts = urlsplit(value)
    if parts.scheme:
        if parts.scheme.lower() in ALLOWED_SCHEMES:
            return None
        return f"absolute {parts.scheme}: link"
    if value.startswith("//"):
        return "protocol-relative link to another host"
    if value.startswith("/"):
        return "absolute path (outside the build folder)"
    if not parts.path:
        return None             # "?query" or "#fragment" on the same page
    target = os.path.normpath(os.path.join(os.path.dirname(page), unquote(parts.path)))
    if os.path.commonpath([root, target]) != root:
        return "leaves the build folder"
    if not os.path.exists(target):
        return "no such file in the build folder"
    frag = unquote(parts.fragment)
    if frag and target.endswith(".html") and os.path.isfile(target) and frag not in anchors_of(target):
        return f"no anchor #{frag} in {os.path.relpath(target, root)}"
    return None


def check(root):
    """Every (file, line, tag, attribute, link, reason) that leaves the site."""
    root = os.path.realpath(root)
    bad = []
    for folder, dirs, files in os.walk(root):
        dirs.sort()
        for name in sorted(files):
            path = os.path.join(folder, name)
            if name.endswith(".html"):
                parser = _Links()
                with open(path, encoding="utf-8", errors="replace") as fh:
                    parser.feed(fh.read())
                parser.close()
                links = parser.links
            elif name.endswith(".css"):
                with open(path, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
                links = [(text.count("\n", 0, m.start()) + 1, "css", "url", m.group(2) or m.group(4) or "")
                         for m in CSS_URL.finditer(text)]
            else:
                continue
            for line, tag, attr, value in links:
                why = problem(root, path, value)
                if why:
                    bad.append((os.path.relpath(path, root), line, tag, attr, value, why))
    return bad


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not os.path.isdir(argv[0]):
        print("usage: python docs/check_links.py BUILD_FOLDER (the folder with index.html)", file=sys.stderr)
        return 2
    root = argv[0]
    pages = sum(1 for _, _, files in os.walk(root) for f in files if f.endswith(".html"))
    if not pages:
        print(f"check_links: no .html file under {root}", file=sys.stderr)
        return 2
    bad = check(root)
    for page, line, tag, attr, value, why in bad:
        print(f"{page}:{line}: <{tag} {attr}={value!r}>: {why}")
    if bad:
        print(f"check_links: {len(bad)} link(s) in {root} leave the site", file=sys.stderr)
        return 1
    print(f"check_links: {pages} pages, every link stays inside {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
