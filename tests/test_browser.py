"""The built book in a real browser: headless Chromium (Debian's /usr/bin/chromium) driven by Playwright.

The book is the one at ``WALKTRAJ_BOOK_HTML`` (a ``_build/html`` folder) when that is set, else it is
built here once (``jupyter-book build``, into a temporary folder). It is served by ``http.server`` on
127.0.0.1 in a thread, and every page of the table of contents is opened and checked: no console
error, every map draws its Leaflet container, layers and one polyline per track, every image loads,
every table-of-contents link resolves.

Offline: the maps' JavaScript and CSS, which folium links from CDNs, are served from local copies
of the same npm packages, fetched with ``npm pack`` into ``~/.cache/walktraj/browser-assets``
(``WALKTRAJ_BROWSER_ASSETS`` overrides) on first use
(the npm registry is reachable from CI), and routed with Playwright's ``context.route``:

=====================================================  ==============================================
URL folium 0.20 / Sphinx asks for                       served from
=====================================================  ==============================================
cdn.jsdelivr.net/npm/NAME@VERSION/PATH                  npm package NAME@VERSION, file PATH (leaflet
                                                        1.9.3, bootstrap 5.2.2, fontawesome-free 6.2.0,
                                                        mathjax 3)
code.jquery.com/jquery-3.7.1.min.js                     npm jquery@3.7.1, dist/jquery.min.js
cdnjs .../Leaflet.awesome-markers/2.0.2/PATH            npm leaflet.awesome-markers@2.0.5, dist/PATH
                                                        (2.0.2 is not on npm; 2.0.5 is the same plugin)
netdna.bootstrapcdn.com/.../bootstrap-glyphicons.css    an empty stylesheet: bootstrap 3.0.0's glyphicons
                                                        file is on no registry (only the marker icon
                                                        glyph is missing)
cdn.jsdelivr.net/gh/python-visualization/folium/...css  an empty stylesheet: a GitHub file, on no registry
tile.openstreetmap.org/Z/X/Y.png                        one blank 256x256 PNG (no tiles offline)
=====================================================  ==============================================

Any other request off 127.0.0.1 is aborted and fails the test, naming the URL.
"""
from __future__ import annotations

import functools
import http.server
import io
import json
import os
import posixpath
import re
import shutil
import subprocess
import sys
import tarfile
import threading
import time
import warnings
from pathlib import Path
from urllib.parse import urljoin, urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
# Outside the repository: the book is built from the repository root, and Sphinx would read the
# packages' README files as pages.
ASSET_CACHE = Path(os.environ.get("WALKTRAJ_BROWSER_ASSETS")
                   or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "walktraj" / "browser-assets")


# ---------------------------------------------------------------- offline assets from npm

def npm_package(spec: str) -> Path:
    """Folder of the npm package ``spec`` (name@version), fetched once with ``npm pack``."""
    safe = re.sub(r"[^A-Za-z0-9._@-]", "_", spec)
    dest = ASSET_CACHE / safe
    if (dest / "package" / "package.json").is_file():
        return dest / "package"
    npm = shutil.which("npm")
    assert npm, "npm is needed to fetch the maps' JavaScript for the offline browser test"
    tmp = ASSET_CACHE / (safe + ".download")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    r = subprocess.run([npm, "pack", spec, "--silent", "--pack-destination", str(tmp)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"npm pack {spec} failed: {r.stderr.strip()[-500:]}"
    tgz = next(tmp.glob("*.tgz"))
    with tarfile.open(tgz) as t:
        t.extractall(tmp, filter="data")  # the "data" filter refuses absolute and ".." members
    tgz.unlink()
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    return dest / "package"


def _blank_png() -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGBA", (256, 256), (240, 240, 240, 255)).save(buf, format="PNG")
    return buf.getvalue()


_CONTENT_TYPES = {".js": "application/javascript", ".css": "text/css", ".png": "image/png",
                  ".woff2": "font/woff2", ".woff": "font/woff", ".ttf": "font/ttf", ".svg": "image/svg+xml",
                  ".eot": "application/vnd.ms-fontobject", ".json": "application/json", ".map": "application/json"}


#: How long a page may take to load and fall quiet (ms). Playwright's 30 s default (and once 120 s,
#: on chapter 5) was exceeded in full test runs on the shared 2-core machine, while the same pages
#: fall quiet in seconds when run alone.
NAV_TIMEOUT_MS = 120_000


class OfflineRouter:
    """Answers the CDN requests of a page from local npm copies (see the module docstring)."""

    EMPTY_CSS = ("netdna.bootstrapcdn.com/bootstrap/3.0.0/css/bootstrap-glyphicons.css",
                 "cdn.jsdelivr.net/gh/python-visualization/folium/folium/templates/leaflet.awesome.rotate.min.css")

    def __init__(self):
        self.blank = _blank_png()
        self.aborted: list[str] = []
        self.served: dict[str, str] = {}

    def resolve(self, url: str):
        """(body bytes, content type) for ``url``, or None when it has no offline copy."""
        u = urlparse(url)
        hp = u.netloc + u.path
        if any(hp == e for e in self.EMPTY_CSS):
            return b"/* offline stand-in: not on any package registry */", "text/css"
        if u.netloc.endswith("tile.openstreetmap.org") and u.path.endswith(".png"):
            return self.blank, "image/png"
        m = re.fullmatch(r"cdn\.jsdelivr\.net/npm/((?:@[^/]+/)?[^/@]+)@([^/]+)/(.+)", hp)
        if m:
            return self._file(f"{m[1]}@{m[2]}", m[3])
        if hp == "code.jquery.com/jquery-3.7.1.min.js":
            return self._file("jquery@3.7.1", "dist/jquery.min.js")
        m = re.fullmatch(r"cdnjs\.cloudflare\.com/ajax/libs/Leaflet\.awesome-markers/2\.0\.2/(.+)", hp)
        if m:
            return self._file("leaflet.awesome-markers@2.0.5", "dist/" + m[1])
        return None

    def _file(self, spec: str, rel: str):
        pkg = npm_package(spec)
        p = (pkg / rel).resolve()
        if not p.is_relative_to(pkg.resolve()) or not p.is_file():
            return None
        return p.read_bytes(), _CONTENT_TYPES.get(p.suffix, "application/octet-stream")

    def handle(self, route):
        url = route.request.url
        host = urlparse(url).hostname or ""
        if host in ("127.0.0.1", "localhost") or url.startswith(("data:", "blob:", "about:")):
            return route.continue_()
        try:
            got = self.resolve(url)
        except Exception as e:  # a route left unanswered would hang the page: answer, and say why
            self.aborted.append(f"{url} ({type(e).__name__}: {e})")
            return route.abort()
        if got is None:
            self.aborted.append(url)
            return route.abort()
        self.served[url] = "local copy"
        return route.fulfill(status=200, body=got[0], headers={"Content-Type": got[1],
                                                                "Access-Control-Allow-Origin": "*"})


# ---------------------------------------------------------------- the book and its server

#: The walk the self-built book adds with ``walktraj add`` before building, as a new user would,
#: under a title that would run script if any page failed to escape it.
ADDED_WALK = "your-walk"
HOSTILE_TITLE = "My walk <script>alert('title')</script> <img src=x onerror=alert('img')> ${alert(1)}"


HOSTILE_DEVICE = "<script>alert('device')</script><b>iPhone</b>"
HOSTILE_FILE_NAME = "walk <img src=y onerror=alert('file')>.zip"


def _hostile_copy(src: Path, dest: Path) -> Path:
    """The Sensor Logger zip with its Metadata.csv's device name replaced by markup: log metadata
    is shown in the book, so it must be escaped there like a title."""
    import csv
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.endswith("Metadata.csv"):
                rows = list(csv.reader(io.StringIO(data.decode("utf-8"))))
                rows[1][rows[0].index("device name")] = HOSTILE_DEVICE
                buf = io.StringIO()
                csv.writer(buf, lineterminator="\n").writerows(rows)
                data = buf.getvalue().encode("utf-8")
            zout.writestr(info, data)
    return dest


@pytest.fixture(scope="session")
def built(tmp_path_factory) -> dict:
    """The book to test: ``html`` folder and the ``walks`` (id -> title) it was built with.

    With ``WALKTRAJ_BOOK_HTML`` set, that build and the manifest it was built from. Otherwise the
    book is built here, from the repository's manifest plus one walk added with ``walktraj add``
    (a copy of the Sensor Logger walk of the offline mirror named :data:`HOSTILE_FILE_NAME`, whose
    metadata names the device :data:`HOSTILE_DEVICE`, titled :data:`HOSTILE_TITLE`), into a
    temporary manifest folder (``WALKTRAJ_MANIFEST_DIR``), so the repository's data/ is untouched.
    """
    from walktraj import datasets

    env = os.environ.get("WALKTRAJ_BOOK_HTML")
    if env:
        p = Path(env)
        assert (p / "index.html").is_file(), f"WALKTRAJ_BOOK_HTML={env} holds no index.html"
        return {"html": p, "walks": {w.id: w.title for w in datasets.walks()}}
    from walktraj.cli import main

    manifest = tmp_path_factory.mktemp("manifest")
    shutil.copy(ROOT / "data" / "walks.toml", manifest / "walks.toml")
    src = Path(os.environ["WALKTRAJ_DATA_MIRROR"]) / "sensorlogger-iphone13" / "SensorLogger-2025-04-28_22-04-35.zip"
    log = _hostile_copy(src, manifest / HOSTILE_FILE_NAME)
    old = os.environ.get("WALKTRAJ_MANIFEST_DIR")
    os.environ["WALKTRAJ_MANIFEST_DIR"] = str(manifest)
    try:
        assert main(["add", str(log), "--id", ADDED_WALK, "--title", HOSTILE_TITLE]) == 0
        walks = {w.id: w.title for w in datasets.walks()}
    finally:
        if old is None:
            os.environ.pop("WALKTRAJ_MANIFEST_DIR")
        else:
            os.environ["WALKTRAJ_MANIFEST_DIR"] = old
    out = tmp_path_factory.mktemp("book")
    jb = Path(sys.executable).with_name("jupyter-book")
    r = subprocess.run([str(jb), "build", str(ROOT), "--config", "book/_config.yml", "--toc", "book/_toc.yml",
                        "--path-output", str(out), "-W", "-n", "--keep-going"],
                       cwd=ROOT, capture_output=True, text=True, timeout=3000,
                       env={**os.environ, "WALKTRAJ_MANIFEST_DIR": str(manifest)})
    assert r.returncode == 0, f"the book does not build:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    html = out / "_build" / "html"
    assert (html / "index.html").is_file()
    return {"html": html, "walks": walks}


@pytest.fixture(scope="session")
def book_html(built) -> Path:
    return built["html"]


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *a):
        pass


@pytest.fixture(scope="session")
def server(book_html):
    handler = functools.partial(_Quiet, directory=str(book_html))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="session")
def browser():
    from playwright.sync_api import sync_playwright

    assert Path(CHROMIUM).is_file(), f"{CHROMIUM} missing: apt-get install chromium (as .ci/run does)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


def toc_pages(book_html: Path) -> list[str]:
    """Pages of the table of contents, relative to ``book_html``: index.html (Jupyter Book makes it
    a redirect to the root page), the root page, then the sidebar navigation's links in order."""
    text = (book_html / "index.html").read_text(encoding="utf-8")
    pages = ["index.html"]
    m = re.search(r'http-equiv="Refresh" content="0; url=([^"]+)"', text, re.I)
    root = m[1] if m else "index.html"
    text = (book_html / root).read_text(encoding="utf-8")
    if root not in pages:
        pages.append(root)
    nav = re.search(r'<nav class="[^"]*bd-docs-nav[^"]*"[^>]*>(.*?)</nav>', text, re.S)
    assert nav, f"{root} has no sidebar navigation"
    for h in re.findall(r'<a class="reference internal[^"]*" href="([^"]+)"', nav[1]):
        h = h.split("#")[0]
        if not h:
            continue
        rel = posixpath.normpath(posixpath.join(posixpath.dirname(root), h))
        if rel not in pages:
            pages.append(rel)
    return pages


@pytest.fixture(scope="session")
def pages(book_html):
    return toc_pages(book_html)


@pytest.fixture(scope="session")
def visited(browser, server, book_html, pages):
    """Every toc page opened once: console errors, failed requests, maps, images, links."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    router = OfflineRouter()
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    ctx.route("**/*", router.handle)
    report = {}
    for rel in pages:
        page = ctx.new_page()
        errors: list[str] = []
        page.on("console", lambda m, e=errors: e.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda exc, e=errors: e.append(f"uncaught: {exc}"))
        # A dialog is script from a title or a log running: record it and close it.
        page.on("dialog", lambda d, e=errors: (e.append(f"dialog opened: {d.message}"), d.dismiss()))
        # ERR_ABORTED is the page cancelling a request itself (Leaflet drops the tiles of a zoom
        # level it left); requests the router refused are counted separately, in "_aborted".
        page.on("requestfailed", lambda r, e=errors: e.append(f"request failed: {r.url} ({r.failure})")
                if "ERR_ABORTED" not in (r.failure or "") else None)
        # requests still open, so that a page that never falls quiet says what it waits for
        pending: dict = {}
        page.on("request", lambda r, p=pending: p.__setitem__(id(r), r.url))
        page.on("requestfinished", lambda r, p=pending: p.pop(id(r), None))
        page.on("requestfailed", lambda r, p=pending: p.pop(id(r), None))
        page.goto(urljoin(server, rel), wait_until="load", timeout=NAV_TIMEOUT_MS)
        try:
            _wait_quiet(page, pending)
        except PlaywrightTimeout:
            # "network idle" is only when to look: a page of the book still waiting for one of its
            # own files is broken (an error, naming the page and the files); otherwise (open
            # requests only to third-party stand-ins served by this test's router, or none that
            # the page reported) it is inspected all the same, with a warning naming them (seen in
            # full runs, never alone)
            own = sorted(u for u in pending.values() if urlparse(u).hostname in ("127.0.0.1", "localhost"))
            msg = (f"{rel}: network still busy {NAV_TIMEOUT_MS / 1000:.0f} s after the page loaded, "
                   f"waiting for {(own or sorted(pending.values()))[:5]}")
            if own:
                errors.append(msg)
            else:
                warnings.warn(msg)
        report[rel] = {"errors": errors, **_inspect(page)}
        page.close()
    ctx.close()
    report["_aborted"] = router.aborted
    return report


#: A page is looked at once none of its requests has been open for this long (ms), as Playwright's
#: "networkidle" means; that event itself once never came on a page with nothing pending.
QUIET_MS = 500


def _wait_quiet(page, pending: dict) -> None:
    """Wait until ``pending`` (the page's open requests) has stayed empty for :data:`QUIET_MS`;
    raise Playwright's TimeoutError after :data:`NAV_TIMEOUT_MS`."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    deadline = time.monotonic() + NAV_TIMEOUT_MS / 1000
    quiet_since = None
    while time.monotonic() < deadline:
        page.wait_for_timeout(100)  # lets the page's request events arrive
        now = time.monotonic()
        if pending:
            quiet_since = None
        elif quiet_since is None:
            quiet_since = now
        elif now - quiet_since >= QUIET_MS / 1000:
            return
    raise PlaywrightTimeout(f"requests still open after {NAV_TIMEOUT_MS} ms")


def _inspect(page) -> dict:
    """Images, maps and links of one loaded page."""
    imgs = page.eval_on_selector_all(
        "img", "els => els.map(i => ({src: i.currentSrc.slice(0, 120), ok: i.complete && i.naturalWidth > 0}))")
    maps = []
    for frame in page.frames:
        if frame == page.main_frame:
            continue
        if not frame.query_selector(".leaflet-container"):
            continue
        frame.wait_for_selector(".leaflet-container .leaflet-tile-pane", state="attached")
        maps.append(frame.evaluate(_MAP_JS))
    main_maps = page.evaluate(_MAP_JS) if page.query_selector(".leaflet-container") else None
    if main_maps and main_maps["containers"]:
        maps.append(main_maps)
    wrappers = page.eval_on_selector_all(
        "div.walktraj-map", "els => els.map(d => ({walk: d.dataset.walk, polylines: +d.dataset.polylines, "
                            "layers: JSON.parse(d.dataset.layers), frame: !!d.querySelector('iframe')}))")
    links = page.eval_on_selector_all("nav.bd-docs-nav a.reference.internal, a.reference.internal",
                                      "els => els.map(a => a.href)")
    ids = page.eval_on_selector_all("[id]", "els => els.map(e => e.id)")
    return {"images": imgs, "maps": maps, "wrappers": wrappers, "links": sorted(set(links)), "ids": ids,
            "title": page.title(), "text": page.inner_text("body")}


# In a map frame: its Leaflet containers, overlay names in the layer control, and the polylines
# (folium names each one poly_line_<hash>) that are on the map with an SVG path in the document.
_MAP_JS = """() => {
  const lines = Object.keys(window).filter(k => k.startsWith('poly_line_') && window[k] && window[k]._path)
                     .filter(k => window[k]._path.isConnected && window[k].getLatLngs().length >= 2);
  return {
    containers: document.querySelectorAll('.leaflet-container').length,
    tiles_pane: document.querySelectorAll('.leaflet-tile-pane').length,
    overlays: Array.from(document.querySelectorAll('.leaflet-control-layers-overlays label'))
                   .map(l => l.textContent.trim()),
    polylines: lines.length,
  };
}"""


# ---------------------------------------------------------------- the checks

def test_every_toc_page_is_served(visited, pages):
    assert len(pages) >= 2
    for rel in pages:
        assert rel in visited and visited[rel]["title"], rel


def test_no_console_errors_on_any_page(visited, pages):
    bad = {rel: visited[rel]["errors"] for rel in pages if visited[rel]["errors"]}
    assert not bad, json.dumps(bad, indent=1)[:4000]


def test_no_request_leaves_the_machine_unanswered(visited):
    assert visited["_aborted"] == [], f"requests with no offline copy: {visited['_aborted'][:20]}"


def test_every_image_loads(visited, pages):
    broken = {rel: [i["src"] for i in visited[rel]["images"] if not i["ok"]] for rel in pages}
    broken = {k: v for k, v in broken.items() if v}
    assert not broken, broken
    assert sum(len(visited[rel]["images"]) for rel in pages) > 0


def test_every_map_has_leaflet_layers_and_polylines(visited, pages):
    maps = [(rel, m) for rel in pages for m in visited[rel]["maps"]]
    assert maps, "no Leaflet map on any page"
    for rel, m in maps:
        assert m["containers"] >= 1 and m["tiles_pane"] >= 1, (rel, m)
        assert m["polylines"] >= 1, (rel, m)


def test_gallery_maps_draw_one_polyline_per_track_and_list_their_layers(visited, pages):
    gal = [rel for rel in pages if rel.endswith("gallery.html")]
    assert gal, "the gallery page is not in the table of contents"
    rel = gal[0]
    wrappers = visited[rel]["wrappers"]
    maps = visited[rel]["maps"]
    assert wrappers, "the gallery shows no map"
    # One iframe per wrapper, in page order (page.frames follows document order).
    assert len(maps) == len(wrappers) and all(w["frame"] for w in wrappers)
    for w, m in zip(wrappers, maps):
        assert m["polylines"] == w["polylines"], (w, m)
        for name in w["layers"]:
            assert name in m["overlays"], (w["walk"], name, m["overlays"])


def test_gallery_has_a_thumbnail_linking_to_each_map(visited, pages, book_html):
    rel = next(rel for rel in pages if rel.endswith("gallery.html"))
    text = (book_html / rel).read_text(encoding="utf-8")
    thumbs = re.findall(r'<figure class="walktraj-thumb".*?<a href="#(map-[a-z0-9-]+)"><img src="data:image/png', text, re.S)
    assert thumbs
    for a in thumbs:
        assert a in visited[rel]["ids"], a


def test_toc_links_resolve(visited, pages, server, book_html):
    for rel in pages:
        for href in visited[rel]["links"]:
            if not href.startswith(server):
                continue
            path, _, frag = href[len(server):].partition("#")
            target = book_html / (path or "index.html")
            assert target.is_file(), f"{rel}: link to missing {href}"
            if frag and path in visited:
                assert frag in visited[path]["ids"], f"{rel}: link to missing anchor {href}"


def test_gallery_shows_every_walk_with_its_title_as_text(visited, pages, built):
    rel = next(rel for rel in pages if rel.endswith("gallery.html"))
    text = visited[rel]["text"]
    for wid, title in built["walks"].items():
        assert wid in text, wid
        # The title is visible as typed: markup in it was escaped, not interpreted.
        assert " ".join(title.split()) in " ".join(text.split()), (wid, title)
    assert len(visited[rel]["wrappers"]) >= 1
