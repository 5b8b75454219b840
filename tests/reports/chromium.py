"""Headless Chromium for the report tests: find it, install it (Debian's ``chromium`` package) when
we are root and it is missing, and load a page to read what the browser made of it.

The page check works with ``--dump-dom``: a copy of the page gets a small probe script that, once the
page has loaded, writes each image's natural size and the page's headings into a ``<pre>`` element;
the DOM Chromium prints afterwards carries them. The report itself is not changed.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
UPDATE_TIMEOUT_S = 300
INSTALL_TIMEOUT_S = 900

PROBE = """
<script>
window.addEventListener("load", function () {
  var images = Array.prototype.map.call(document.images, function (img) {
    return {alt: img.alt, complete: img.complete, width: img.naturalWidth, height: img.naturalHeight};
  });
  var headings = Array.prototype.map.call(document.querySelectorAll("h1, h2, h3"), function (h) {
    return h.textContent.trim();
  });
  var out = document.createElement("pre");
  out.id = "uavbench-probe";
  out.textContent = JSON.stringify({title: document.title, images: images, headings: headings});
  document.body.appendChild(out);
});
</script>
"""


def _apt(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    return subprocess.run(["apt-get", *args], capture_output=True, text=True, timeout=timeout, env=env)


def _have_package_lists() -> bool:
    lists = Path("/var/lib/apt/lists")
    return lists.is_dir() and any(lists.glob("*_Packages*"))


def install_chromium() -> str | None:
    """apt-get install chromium (apt-get update first when there are no package lists, or when the
    install fails on stale ones). Returns None on success, else why it failed."""
    if shutil.which("apt-get") is None:
        return "apt-get is not available on this machine"
    try:
        updated = False
        if not _have_package_lists():
            upd = _apt(["update", "-q"], UPDATE_TIMEOUT_S)
            if upd.returncode != 0:
                return f"apt-get update failed: {upd.stderr.strip()[-300:]}"
            updated = True
        inst = _apt(["install", "-y", "-q", "chromium"], INSTALL_TIMEOUT_S)
        if inst.returncode != 0 and not updated:
            upd = _apt(["update", "-q"], UPDATE_TIMEOUT_S)
            if upd.returncode != 0:
                return f"apt-get update failed: {upd.stderr.strip()[-300:]}"
            inst = _apt(["install", "-y", "-q", "chromium"], INSTALL_TIMEOUT_S)
        if inst.returncode != 0:
            return f"apt-get install chromium failed: {inst.stderr.strip()[-300:]}"
    except subprocess.TimeoutExpired as exc:
        return f"apt-get {' '.join(exc.cmd[1:2])} took longer than {exc.timeout:g} s"
    except OSError as exc:
        return f"apt-get could not run: {exc}"
    if not Path(CHROMIUM).exists():
        return f"apt-get installed chromium, but {CHROMIUM} is still missing"
    return None


def ensure_chromium() -> tuple[str | None, str]:
    """(path, '') when Chromium is there or could be installed, else (None, the reason)."""
    if Path(CHROMIUM).exists():
        return CHROMIUM, ""
    if os.geteuid() != 0:
        return None, f"{CHROMIUM} is missing and we are not root, so `apt-get install chromium` cannot run"
    reason = install_chromium()
    if reason is not None:
        return None, reason
    return CHROMIUM, ""


def _flags(profile: str) -> list[str]:
    return [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-extensions",
        "--disable-background-networking",
        "--disable-sync",
        "--mute-audio",
        f"--user-data-dir={profile}",
        "--hide-scrollbars",
    ]


def probe_page(chromium: str, page: Path, timeout: float = 60.0) -> dict[str, object]:
    """Load a copy of ``page`` with the probe script in headless Chromium; what the probe saw."""
    text = page.read_text(encoding="utf-8")
    marker = "</body>"
    if marker not in text:
        raise AssertionError(f"{page} has no </body>")
    with tempfile.TemporaryDirectory(prefix="uavbench-chromium-") as tmp:
        probed = page.with_name(page.stem + ".probe.html")
        probed.write_text(text.replace(marker, PROBE + marker, 1), encoding="utf-8")
        try:
            proc = subprocess.run(
                [chromium, *_flags(tmp), "--virtual-time-budget=10000", "--dump-dom", probed.resolve().as_uri()],
                capture_output=True,
                text=True,
                timeout=timeout,
            )
        finally:
            probed.unlink(missing_ok=True)
    found = re.search(r'<pre id="uavbench-probe">(.*?)</pre>', proc.stdout, re.S)
    if found is None:
        raise AssertionError(f"the probe did not run (exit {proc.returncode}): {proc.stderr[-2000:]}")
    data: dict[str, object] = json.loads(html.unescape(found.group(1)))
    return data


def screenshot(
    chromium: str, page: Path, out: Path, width: int = 1400, height: int = 2400, timeout: float = 60.0
) -> Path:
    """A PNG of the page as headless Chromium renders it."""
    with tempfile.TemporaryDirectory(prefix="uavbench-chromium-") as tmp:
        proc = subprocess.run(
            [
                chromium,
                *_flags(tmp),
                f"--window-size={width},{height}",
                "--virtual-time-budget=10000",
                f"--screenshot={out}",
                page.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    if not out.exists():
        raise AssertionError(f"no screenshot (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return out
