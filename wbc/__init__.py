"""The QP whole-body controller on Pinocchio dynamics (issue 3)."""
