"""CycloneDDS IDL types laid out as the Booster SDK's messages on the wire; imported only by the
booster transport's robot side (sdk/booster.py, needs cyclonedds).

Type names, field names, field types and field order follow Booster's message definitions (the
`booster_interface` and `booster_msgs` packages, as the SDK's Fast DDS announces them in
discovery: ROS 2 style `<package>::msg::dds_::<Name>_`). Note the orders that differ from
stridelab's own messages: `LowState` carries `motor_state_parallel` before `motor_state_serial`, and
the command type codes are PARALLEL 0, SERIAL 1. All are @final structs in XCDR1, which is what the
SDK's Fast DDS writes and reads.

Kept in its own module and without `from __future__ import annotations`: cyclonedds resolves string
annotations against the module's globals (see _dds_types.py).
"""
from dataclasses import dataclass

import cyclonedds.idl.annotations as annotate
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, sequence, uint8, uint32

BOOSTER_SERIAL, BOOSTER_PARALLEL = 1, 0   # LowCmd.cmd_type (an enum on the wire: 4 bytes)


@dataclass
@annotate.final
class MotorCmd_(IdlStruct, typename="booster_interface::msg::dds_::MotorCmd_"):
    mode: uint8
    q: float32
    dq: float32
    tau: float32
    kp: float32
    kd: float32
    weight: float32


@dataclass
@annotate.final
class LowCmd_(IdlStruct, typename="booster_interface::msg::dds_::LowCmd_"):
    cmd_type: uint32
    motor_cmd: sequence[MotorCmd_]


@dataclass
@annotate.final
class ImuState_(IdlStruct, typename="booster_interface::msg::dds_::ImuState_"):
    rpy: array[float32, 3]
    gyro: array[float32, 3]
    acc: array[float32, 3]


@dataclass
@annotate.final
class MotorState_(IdlStruct, typename="booster_interface::msg::dds_::MotorState_"):
    mode: uint8
    q: float32
    dq: float32
    ddq: float32
    tau_est: float32
    temperature: uint8
    lost: uint32
    reserve: array[uint32, 2]


@dataclass
@annotate.final
class LowState_(IdlStruct, typename="booster_interface::msg::dds_::LowState_"):
    imu_state: ImuState_
    motor_state_parallel: sequence[MotorState_]
    motor_state_serial: sequence[MotorState_]


@dataclass
@annotate.final
class RpcReqMsg_(IdlStruct, typename="booster_msgs::msg::dds_::RpcReqMsg_"):
    """A request to a Booster service: `header` is JSON {"api_id", "expect_response"}, `body` the
    call's JSON parameters, `uuid` pairs it with its response."""

    uuid: str
    header: str
    body: str


@dataclass
@annotate.final
class RpcRespMsg_(IdlStruct, typename="booster_msgs::msg::dds_::RpcRespMsg_"):
    """A service's answer: `header` is JSON {"status"} (0 success), `body` the result's JSON."""

    uuid: str
    header: str
    body: str
