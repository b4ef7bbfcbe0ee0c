"""The numbers of docs/metrics.md: the recorder lives in stridelab.control.metrics (the deploy
runner in sdk/ reports the same keys, and sdk/ may not import studies/); re-exported here."""
from stridelab.control.metrics import (RMSE_SAMPLE_S, SETTLE_AFTER_GAIT_S, SETTLE_AFTER_START_S,
                                       SETTLE_AFTER_VELOCITY_S, MetricsRecorder)

__all__ = ["MetricsRecorder", "RMSE_SAMPLE_S", "SETTLE_AFTER_GAIT_S", "SETTLE_AFTER_START_S", "SETTLE_AFTER_VELOCITY_S"]
