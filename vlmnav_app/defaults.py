"""The defaults every front end shares (console, `episode`, `eval`): one place for each number."""

from __future__ import annotations

# Step budget per subtask, as the paper's public code: 40 for ObjectNav, 30 per GOAT subtask.
MAX_STEPS = {"objectnav": 40, "goat": 30}
MAX_STEPS_OBJECTNAV = MAX_STEPS["objectnav"]
# Success region: metres from the object's footprint. Habitat / GOAT-Bench use 1.0; the paper's
# ObjectNav text says 1.2 (docs/RESULTS.md's ObjectNav tables use 1.2 via the sweep files).
SUCCESS_DISTANCE_M = 1.0
PAPER_OBJECTNAV_SUCCESS_DISTANCE_M = 1.2
# Every run writes its replay images (annotated view, camera image, explored map a step, JPEG;
# ~60 KB a step, docs/EVALUATION.md) unless told not to: large sweeps turn them off.
REPLAY_IMAGES = True
