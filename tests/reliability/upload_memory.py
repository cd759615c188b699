"""Peak memory of eight goal uploads at once (docs/RELIABILITY.md, "Round two"): one 84 KB PNG
(flat 5000x5000, 75 MB once decoded) handed to `ConsoleApp.upload_goal` by eight threads at the
same moment, as viser's callback pool delivers concurrent uploads. Prints the process's peak RSS
before and after. Not a pass/fail test (RSS depends on the machine):

    PYTHONPATH=$PWD python -m tests.reliability.upload_memory
"""

from __future__ import annotations

import io
import resource
import threading
import time

import numpy as np
from PIL import Image

from vlmnav_app.testing.console import console_app

UPLOADS = 8
SIDE = 5000


def main() -> None:
    buffer = io.BytesIO()
    Image.fromarray(np.full((SIDE, SIDE, 3), 77, np.uint8)).save(buffer, format="PNG")
    content = buffer.getvalue()
    with console_app() as app:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        barrier, outcomes = threading.Barrier(UPLOADS), []

        def upload() -> None:
            barrier.wait()
            try:
                outcomes.append(app.upload_goal(content))
            except Exception as error:  # the old code decoded here and raised its UploadError
                outcomes.append(error)

        threads = [threading.Thread(target=upload) for _ in range(UPLOADS)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        for outcome in outcomes:
            if hasattr(outcome, "result"):
                outcome.result(120)
        while app.worker.busy:
            time.sleep(0.05)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    accepted = sum(hasattr(outcome, "result") for outcome in outcomes)
    print(f"{UPLOADS} uploads of {len(content) / 1e3:.0f} KB ({SIDE}x{SIDE}): peak RSS {before / 1024:.0f} MB "
          f"before, {peak / 1024:.0f} MB after (+{(peak - before) / 1024:.0f} MB); {accepted} accepted, "
          f"{UPLOADS - accepted} refused as busy")


if __name__ == "__main__":
    main()
