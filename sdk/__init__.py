"""The deploy interface: LowCmd / LowState messages shaped like the Booster SDK's and
publish/subscribe channels over an in-process bus or CycloneDDS (`cyclonedds` is imported only when
the "dds" transport is made).

    from stridelab.sdk import make_channel_factory, LowState, TOPIC_LOW_STATE
"""
from .channels import (DEFAULT_DOMAIN_ID, TOPIC_JOINT_CTRL, TOPIC_LOW_STATE, TRANSPORTS, Publisher, Subscriber,
                       dds_config, make_channel_factory)
from .messages import (CMD_TYPES, MODE_CUSTOM, MODE_DAMPING, MODE_PREPARE, MODE_WALKING, ImuState, LowCmd,
                       LowState, MotorCmd, MotorState, joint_command_from_low_cmd, low_cmd_from_joint_command,
                       low_state_from_robot_state, robot_state_from_low_state, rpy_to_quat)

__all__ = [
    "CMD_TYPES", "DEFAULT_DOMAIN_ID", "ImuState", "LowCmd", "LowState", "MODE_CUSTOM", "MODE_DAMPING",
    "MODE_PREPARE", "MODE_WALKING", "MotorCmd", "MotorState", "Publisher", "Subscriber", "TOPIC_JOINT_CTRL",
    "TOPIC_LOW_STATE", "TRANSPORTS", "dds_config", "joint_command_from_low_cmd", "low_cmd_from_joint_command",
    "low_state_from_robot_state", "make_channel_factory", "robot_state_from_low_state", "rpy_to_quat",
]
