"""Headless Chromium for the console's browser tests and benchmark: Debian's `chromium` driven
by the Playwright Python package (never `playwright install`, which downloads a browser)."""

from __future__ import annotations

import shutil
from contextlib import contextmanager
from typing import Iterator

CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
)

# Installed in the page before any script: records when each <img> gets a new src (viser
# swaps blob URLs on every image update), when that image is on screen, and when buttons are
# pressed, all on the page's clock.
INSTRUMENT_JS = """
(() => {
  window.__imgChanges = [];
  window.__clicks = [];
  const seen = new WeakMap();
  const note = (img) => {
    const src = img.getAttribute('src') || '';
    if (seen.get(img) !== src) {
      seen.set(img, src);
      const change = {t: performance.now(), label: img.__label || labelOf(img), painted: null};
      window.__imgChanges.push(change);
      // On screen: decoded, then the next frame has been drawn (rAF runs before that frame's
      // paint; a task queued from it runs after it).
      const onScreen = () => requestAnimationFrame(() => setTimeout(() => { change.painted = performance.now(); }, 0));
      (img.decode ? img.decode() : Promise.resolve()).then(onScreen, onScreen);
    }
  };
  const labelOf = (img) => {
    let node = img;
    for (let depth = 0; node && depth < 6; depth++, node = node.parentElement) {
      const text = (node.innerText || '').trim();
      if (text) { img.__label = text.split('\\n')[0]; return img.__label; }
    }
    return '';
  };
  new MutationObserver((records) => {
    for (const r of records) {
      if (r.type === 'attributes' && r.target.tagName === 'IMG') note(r.target);
      for (const n of r.addedNodes || []) {
        if (n.tagName === 'IMG') note(n);
        if (n.querySelectorAll) n.querySelectorAll('img').forEach(note);
      }
    }
  }).observe(document, {subtree: true, childList: true, attributes: true, attributeFilter: ['src']});
  document.addEventListener('pointerdown', (e) => {
    const button = e.target.closest && e.target.closest('button');
    if (button) window.__clicks.push({t: performance.now(), label: (button.innerText || '').trim()});
  }, true);
})();
"""


# Installed by `watch_notifications`: every notification shown, in order, as its text (viser's
# notifications are Mantine ones; each element is counted once, so a repeated message counts).
NOTIFICATIONS_JS = """
(() => {
  window.__notifications = [];
  const seen = new WeakSet();
  setInterval(() => {
    document.querySelectorAll('[class*="Notification-root"]').forEach((el) => {
      const text = (el.innerText || '').trim();
      if (!seen.has(el) && text) { seen.add(el); window.__notifications.push(text); }
    });
  }, 50);
})();
"""


def watch_notifications(page) -> None:
    """Call before `goto`; then `notifications(page)` lists every notification shown."""
    page.add_init_script(NOTIFICATIONS_JS)


def notifications(page) -> list[str]:
    return page.evaluate("() => window.__notifications || []")


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@contextmanager
def headless_browser() -> Iterator:
    """A Playwright Browser (headless Debian Chromium); open pages with `new_page(browser)`."""
    from playwright.sync_api import sync_playwright

    executable = chromium_path()
    if executable is None:
        raise RuntimeError("chromium is not installed (apt-get install -y chromium)")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, args=list(CHROMIUM_ARGS))
        try:
            yield browser
        finally:
            browser.close()


def new_page(browser, viewport=(1600, 900)):
    """A page in a fresh browser context (its own cookies), instrumented with INSTRUMENT_JS."""
    context = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    page = context.new_page()
    page.add_init_script(INSTRUMENT_JS)
    return page


@contextmanager
def headless_chromium(viewport=(1600, 900)) -> Iterator:
    """A Playwright page in headless Debian Chromium, instrumented with INSTRUMENT_JS."""
    with headless_browser() as browser:
        yield new_page(browser, viewport)


def wait_connected(page, timeout_ms: float = 60_000) -> None:
    """Until the viser client shows its GUI (no longer 'Connecting...')."""
    page.wait_for_function(
        "() => document.body && document.body.innerText.length > 0"
        " && !document.body.innerText.includes('Connecting')",
        timeout=timeout_ms,
    )


def image_srcs(page) -> dict[str, str]:
    """The current src of every labelled sidebar image, by its label text."""
    return page.evaluate(
        """() => {
          const out = {};
          document.querySelectorAll('img').forEach((img) => {
            let node = img, label = '';
            for (let d = 0; node && d < 6 && !label; d++, node = node.parentElement) {
              label = ((node.innerText || '').trim().split('\\n')[0]) || '';
            }
            if (label) out[label] = img.getAttribute('src') || '';
          });
          return out;
        }"""
    )
