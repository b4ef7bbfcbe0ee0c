"""What a 500 Hz loop in Python needs from the interpreter.

The garbage collector's full collections walk every object the process holds. In a deploy
process holding the T1's controller a full collection takes about 45 ms (28 ms in the bridge),
close to the 50 ms after which the runner trips on a stale LowState, and the collector starts
them by allocation counts, so a run meets one at the same moment every time. `freeze_heap`,
called once a loop's set-up is done, moves everything alive into the permanent generation
(`gc.freeze`): later collections walk only what the loop itself allocated (0.4 ms).
"""
from __future__ import annotations

import gc


def freeze_heap() -> None:
    """Collect once, then exempt every object alive now from later collections."""
    gc.collect()
    gc.freeze()
