"""ROS 2 types as Cyclone DDS IDL structs, with their wire type names."""
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t


@dataclass
class Time(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Header(IdlStruct, typename='std_msgs::msg::dds_::Header_'):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ''


@dataclass
class Point(IdlStruct, typename='geometry_msgs::msg::dds_::Point_'):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename='geometry_msgs::msg::dds_::Quaternion_'):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
class Pose(IdlStruct, typename='geometry_msgs::msg::dds_::Pose_'):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename='geometry_msgs::msg::dds_::PoseStamped_'):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Pose2D(IdlStruct, typename='geometry_msgs::msg::dds_::Pose2D_'):
    x: t.float64 = 0.0
    y: t.float64 = 0.0
    theta: t.float64 = 0.0


@dataclass
class Pose2DShort(IdlStruct, typename='geometry_msgs::msg::dds_::Pose2D_'):
    """A malformed Pose2D: the right type name, 2 bytes of payload."""

    junk: t.uint16 = 0


@dataclass
class Gid(IdlStruct, typename='rmw_dds_common::msg::dds_::Gid_'):
    data: t.array[t.uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename='rmw_dds_common::msg::dds_::NodeEntitiesInfo_'):
    node_namespace: str = ''
    node_name: str = ''
    reader_gid_seq: t.sequence[Gid] = field(default_factory=list)
    writer_gid_seq: t.sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename='rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_'):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: t.sequence[NodeEntitiesInfo] = field(default_factory=list)


@dataclass
class Thing(IdlStruct, typename='interop_msgs::msg::dds_::Thing_'):
    """A type no nerfpush table knows (a peer's own message)."""

    value: t.uint32 = 0


@dataclass
class PushAction(IdlStruct, typename='nerfpush_msgs::msg::dds_::PushAction_'):
    phi: t.float64 = 0.0
    theta: t.float64 = 0.0
    length_fraction: t.float64 = 0.0


# rmw_cyclonedds's service mapping: the request and the reply start with its
# `cdds_request_header` (the client's 64-bit guid and the sequence number), then the message.
@dataclass
class PredictBatchRequestCyclone(IdlStruct, typename='nerfpush_msgs::srv::dds_::PredictBatch_Request_'):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    model: str = ''
    states: t.sequence['Pose2D'] = field(default_factory=list)
    actions: t.sequence[PushAction] = field(default_factory=list)
    with_tip_probabilities: bool = False


@dataclass
class PredictBatchResponseCyclone(IdlStruct, typename='nerfpush_msgs::srv::dds_::PredictBatch_Response_'):
    client_guid: t.uint64 = 0
    sequence_number: t.int64 = 0
    success: bool = False
    message: str = ''
    next_states: t.sequence['Pose2D'] = field(default_factory=list)
    tip_probabilities: t.sequence[t.float32] = field(default_factory=list)
