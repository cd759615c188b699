"""The teaching lab: the current observation through every method side by side (Compare), the
method's settings changed live on the same observation (What if), one step taken apart stage by
stage (Explain), and a quiz (Be the VLM). Pure logic over the core's parts (an env, the
session's agent, its backend); the browser part, ui/ (the console's four lab tabs), only draws it.

Nothing here re-implements the method: every image and prompt is the registered method's own
`propose` on an observation; outcomes are the oracle's own valuation (vlm/oracle.py)."""
