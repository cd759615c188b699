"""What tests (and the benchmarks) use to drive the front ends as a user would: headless Chromium
(browser.py) and the console in a subprocess or in-process on a free port (console.py)."""
