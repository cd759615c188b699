"""viser's own browser warnings, in the product's words (the console and the replay send it).

viser 1.1.1's client (client/src/BrowserWarning.tsx) shows "Software WebGL rendering detected"
on every page load in a browser without a GPU (SwiftShader, llvmpipe), with autoClose off: it
sat over the 3D view until closed by hand. It is a client-side toast with no server setting,
so the front end sends a small script (viser's RunJavascriptMessage, the way viser itself ships
plotly.js) that watches for that toast: the first time in a browser it is reworded and closes
by itself; after that (localStorage) it is closed at once. A page that draws no 3D view (a
study whose blocks never show it) closes it at once and says nothing: there is no view to lag.
The same script makes every notification's text wrap (viser clips it to one line).
"""

from __future__ import annotations

import json

import viser

from . import viser_internals

VISER_TITLE = "Software WebGL rendering detected"
TITLE = "No GPU for the 3D view"
BODY = ("This browser draws the 3D view in software, so it may lag. The agent's camera images "
        "and the panels are not affected. (Said once in this browser.)")
SAID_KEY = "vlmnav-console:software-webgl-said"
SHOW_MS = 8000

# viser's notifications clip their text to one line with an ellipsis: a long path (where
# recording goes) was cut off mid-name. They wrap instead, a long path anywhere.
WRAP_CSS = ('[class*="Notification-description"] { white-space: normal !important; '
            'overflow-wrap: anywhere !important; text-overflow: clip !important; overflow: visible !important; '
            '-webkit-line-clamp: unset !important; display: block !important; }')

SCRIPT = """
(() => {
  if (window.__vlmnavWebglNote) return;
  window.__vlmnavWebglNote = true;
  const style = document.createElement('style');
  style.textContent = %(wrap_css)s;
  document.head.appendChild(style);
  const handle = (root) => {
    const title = root.querySelector('[class*="Notification-title"]');
    if (root.__vlmnavSeen || !title || title.textContent.trim() !== %(viser_title)s) return;
    root.__vlmnavSeen = true;
    const close = () => {
      const button = root.querySelector('[class*="Notification-closeButton"]');
      if (button) button.click(); else root.remove();
    };
    if (!%(three_d)s) { close(); return; }
    let said = false;
    try { said = localStorage.getItem(%(key)s) === "1"; localStorage.setItem(%(key)s, "1"); } catch (e) {}
    if (said) { close(); return; }
    title.textContent = %(title)s;
    const body = root.querySelector('[class*="Notification-description"]');
    if (body) body.textContent = %(body)s;
    setTimeout(close, %(show_ms)d);
  };
  const scan = () => document.querySelectorAll('[class*="Notification-root"]').forEach(handle);
  new MutationObserver(scan).observe(document.body, {subtree: true, childList: true});
  scan();
})();
"""


def script(three_d: bool = True) -> str:
    return SCRIPT % {"wrap_css": json.dumps(WRAP_CSS), "viser_title": json.dumps(VISER_TITLE), "key": json.dumps(SAID_KEY),
                     "title": json.dumps(TITLE), "body": json.dumps(BODY), "show_ms": SHOW_MS,
                     "three_d": json.dumps(three_d)}


def reword_software_webgl_toast(server: viser.ViserServer, three_d: bool = True) -> None:
    """Once per server: the message is kept in viser's scene state, so every tab that connects,
    now or later, runs it (as viser sends plotly.js). `three_d`: whether its pages draw a 3D
    view at all (False: the toast is closed unsaid)."""
    viser_internals.run_javascript(server.gui, script(three_d))
