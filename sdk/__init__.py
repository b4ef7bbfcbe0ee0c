"""The deploy interface: LowCmd / LowState messages, channels, bridge and deploy runner (issue 6)."""
