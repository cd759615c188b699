"""Benchmarks and the docs' screenshots: each drives a front end (the console, a per-client
server, the lab's tabs, the replay, the method, an in-flight eval, the VLM calls of an episode)
and measures it or photographs it. Run by `vlmnav-app console-perf`, `sessions-perf`, `lab-perf`,
`replay-perf`, `perf-method` and `python -m vlmnav_app.bench.<module>`; no feature imports them."""
