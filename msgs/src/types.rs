//! The message structs. Field order and types follow the `.msg` files exactly: CDR has no field
//! names, so order is the wire format.
use crate::{ros_message, RosMessage, TypeInfo};

// ---- builtin_interfaces -------------------------------------------------------------------------

ros_message! {
    /// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch (or sim start).
    Time = "builtin_interfaces/msg/Time", "std/builtin_interfaces/msg/Time.msg", deps [] {
        sec: i32,
        nanosec: u32,
    }
}

ros_message! {
    /// builtin_interfaces/msg/Duration.
    Duration = "builtin_interfaces/msg/Duration", "std/builtin_interfaces/msg/Duration.msg", deps [] {
        sec: i32,
        nanosec: u32,
    }
}

impl Time {
    pub fn from_nanos(ns: i64) -> Time {
        Time {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    pub fn to_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    pub fn from_secs_f64(s: f64) -> Time {
        Time::from_nanos((s * 1e9).round() as i64)
    }
}

// ---- std_msgs -----------------------------------------------------------------------------------

ros_message! {
    /// std_msgs/msg/Header.
    Header = "std_msgs/msg/Header", "std/std_msgs/msg/Header.msg", deps [Time] {
        stamp: Time,
        frame_id: String,
    }
}

impl Header {
    pub fn new(stamp: Time, frame_id: impl Into<String>) -> Header {
        Header {
            stamp,
            frame_id: frame_id.into(),
        }
    }
}

ros_message! {
    /// std_msgs/msg/String.
    StringMsg = "std_msgs/msg/String", "std/std_msgs/msg/String.msg", deps [] {
        data: String,
    }
}

// ---- geometry_msgs ------------------------------------------------------------------------------

ros_message! {
    /// geometry_msgs/msg/Point.
    Point = "geometry_msgs/msg/Point", "std/geometry_msgs/msg/Point.msg", deps [] {
        x: f64,
        y: f64,
        z: f64,
    }
}

ros_message! {
    /// geometry_msgs/msg/Point32.
    Point32 = "geometry_msgs/msg/Point32", "std/geometry_msgs/msg/Point32.msg", deps [] {
        x: f32,
        y: f32,
        z: f32,
    }
}

ros_message! {
    /// geometry_msgs/msg/Vector3.
    Vector3 = "geometry_msgs/msg/Vector3", "std/geometry_msgs/msg/Vector3.msg", deps [] {
        x: f64,
        y: f64,
        z: f64,
    }
}

ros_message! {
    /// geometry_msgs/msg/Quaternion; the default is the identity rotation, as in the `.msg` file.
    Quaternion = "geometry_msgs/msg/Quaternion", "std/geometry_msgs/msg/Quaternion.msg", deps [] {
        x: f64 = 0.0,
        y: f64 = 0.0,
        z: f64 = 0.0,
        w: f64 = 1.0,
    }
}

impl Quaternion {
    /// Rotation by `yaw` about z.
    pub fn from_yaw(yaw: f64) -> Quaternion {
        let (s, c) = (yaw / 2.0).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// Yaw (rotation about z) of this rotation, in [-pi, pi].
    pub fn yaw(&self) -> f64 {
        (2.0 * (self.w * self.z + self.x * self.y))
            .atan2(1.0 - 2.0 * (self.y * self.y + self.z * self.z))
    }
}

ros_message! {
    /// geometry_msgs/msg/Pose.
    Pose = "geometry_msgs/msg/Pose", "std/geometry_msgs/msg/Pose.msg", deps [Point, Quaternion] {
        position: Point,
        orientation: Quaternion,
    }
}

ros_message! {
    /// geometry_msgs/msg/Pose2D: the SE(2) state (x, y, theta) of the graph.
    Pose2D = "geometry_msgs/msg/Pose2D", "std/geometry_msgs/msg/Pose2D.msg", deps [] {
        x: f64,
        y: f64,
        theta: f64,
    }
}

impl Pose2D {
    pub fn new(x: f64, y: f64, theta: f64) -> Pose2D {
        Pose2D { x, y, theta }
    }
}

ros_message! {
    /// geometry_msgs/msg/PoseStamped.
    PoseStamped = "geometry_msgs/msg/PoseStamped", "std/geometry_msgs/msg/PoseStamped.msg", deps [Header, Pose] {
        header: Header,
        pose: Pose,
    }
}

ros_message! {
    /// geometry_msgs/msg/Polygon.
    Polygon = "geometry_msgs/msg/Polygon", "std/geometry_msgs/msg/Polygon.msg", deps [Point32] {
        points: Vec<Point32>,
    }
}

ros_message! {
    /// geometry_msgs/msg/PolygonStamped.
    PolygonStamped = "geometry_msgs/msg/PolygonStamped", "std/geometry_msgs/msg/PolygonStamped.msg", deps [Header, Polygon] {
        header: Header,
        polygon: Polygon,
    }
}

ros_message! {
    /// geometry_msgs/msg/Transform.
    Transform = "geometry_msgs/msg/Transform", "std/geometry_msgs/msg/Transform.msg", deps [Vector3, Quaternion] {
        translation: Vector3,
        rotation: Quaternion,
    }
}

ros_message! {
    /// geometry_msgs/msg/TransformStamped.
    TransformStamped = "geometry_msgs/msg/TransformStamped", "std/geometry_msgs/msg/TransformStamped.msg", deps [Header, Transform] {
        header: Header,
        child_frame_id: String,
        transform: Transform,
    }
}

// ---- sensor_msgs, tf2_msgs, rosgraph_msgs -------------------------------------------------------

ros_message! {
    /// sensor_msgs/msg/JointState.
    JointState = "sensor_msgs/msg/JointState", "std/sensor_msgs/msg/JointState.msg", deps [Header] {
        header: Header,
        name: Vec<String>,
        position: Vec<f64>,
        velocity: Vec<f64>,
        effort: Vec<f64>,
    }
}

ros_message! {
    /// tf2_msgs/msg/TFMessage.
    TFMessage = "tf2_msgs/msg/TFMessage", "std/tf2_msgs/msg/TFMessage.msg", deps [TransformStamped] {
        transforms: Vec<TransformStamped>,
    }
}

ros_message! {
    /// rosgraph_msgs/msg/Clock: simulation time, published by panda_sim.
    Clock = "rosgraph_msgs/msg/Clock", "std/rosgraph_msgs/msg/Clock.msg", deps [Time] {
        clock: Time,
    }
}

// ---- service_msgs, unique_identifier_msgs: parts of the types rosidl derives for services and actions

ros_message! {
    /// service_msgs/msg/ServiceEventInfo: the `info` of every service's `_Event` message.
    ServiceEventInfo = "service_msgs/msg/ServiceEventInfo", "std/service_msgs/msg/ServiceEventInfo.msg", deps [Time] {
        event_type: u8,
        stamp: Time,
        client_gid: [u8; 16],
        sequence_number: i64,
    }
}

impl ServiceEventInfo {
    pub const REQUEST_SENT: u8 = 0;
    pub const REQUEST_RECEIVED: u8 = 1;
    pub const RESPONSE_SENT: u8 = 2;
    pub const RESPONSE_RECEIVED: u8 = 3;
}

ros_message! {
    /// unique_identifier_msgs/msg/UUID: an action's goal id.
    #[allow(clippy::upper_case_acronyms)]
    UUID = "unique_identifier_msgs/msg/UUID", "std/unique_identifier_msgs/msg/UUID.msg", deps [] {
        uuid: [u8; 16],
    }
}

// ---- rcl_interfaces, action_msgs: what every node and action server publishes -----------------
// /rosout, /parameter_events and an action's status topic: their structs give bags their schema
// and type hash (the nodes publish them through ros2-client's own types).

ros_message! {
    /// rcl_interfaces/msg/Log: one `/rosout` line.
    Log = "rcl_interfaces/msg/Log", "std/rcl_interfaces/msg/Log.msg", deps [Time] {
        stamp: Time,
        level: u8,
        name: String,
        msg: String,
        file: String,
        function: String,
        line: u32,
    }
}

ros_message! {
    /// rcl_interfaces/msg/ParameterValue.
    ParameterValue = "rcl_interfaces/msg/ParameterValue", "std/rcl_interfaces/msg/ParameterValue.msg", deps [] {
        r#type: u8,
        bool_value: bool,
        integer_value: i64,
        double_value: f64,
        string_value: String,
        byte_array_value: Vec<u8>,
        bool_array_value: Vec<bool>,
        integer_array_value: Vec<i64>,
        double_array_value: Vec<f64>,
        string_array_value: Vec<String>,
    }
}

ros_message! {
    /// rcl_interfaces/msg/Parameter.
    Parameter = "rcl_interfaces/msg/Parameter", "std/rcl_interfaces/msg/Parameter.msg", deps [ParameterValue] {
        name: String,
        value: ParameterValue,
    }
}

ros_message! {
    /// rcl_interfaces/msg/ParameterEvent: one `/parameter_events` message.
    ParameterEvent = "rcl_interfaces/msg/ParameterEvent", "std/rcl_interfaces/msg/ParameterEvent.msg", deps [Time, Parameter] {
        stamp: Time,
        node: String,
        new_parameters: Vec<Parameter>,
        changed_parameters: Vec<Parameter>,
        deleted_parameters: Vec<Parameter>,
    }
}

ros_message! {
    /// action_msgs/msg/GoalInfo.
    GoalInfo = "action_msgs/msg/GoalInfo", "std/action_msgs/msg/GoalInfo.msg", deps [UUID, Time] {
        goal_id: UUID,
        stamp: Time,
    }
}

ros_message! {
    /// action_msgs/msg/GoalStatus.
    GoalStatus = "action_msgs/msg/GoalStatus", "std/action_msgs/msg/GoalStatus.msg", deps [GoalInfo] {
        goal_info: GoalInfo,
        status: i8,
    }
}

ros_message! {
    /// action_msgs/msg/GoalStatusArray: an action's `_action/status` topic.
    GoalStatusArray = "action_msgs/msg/GoalStatusArray", "std/action_msgs/msg/GoalStatusArray.msg", deps [GoalStatus] {
        status_list: Vec<GoalStatus>,
    }
}

// ---- nerfpush_msgs ------------------------------------------------------------------------------

ros_message! {
    /// nerfpush_msgs/msg/PushAction: the report's (phi, theta, l).
    PushAction = "nerfpush_msgs/msg/PushAction", "msg/PushAction.msg", deps [] {
        phi: f64,
        theta: f64,
        length_fraction: f64,
    }
}

ros_message! {
    /// nerfpush_msgs/msg/PushRequest: a push in the action space, for action_sampler to ground.
    PushRequest = "nerfpush_msgs/msg/PushRequest", "msg/PushRequest.msg", deps [Header, PushAction, Pose2D] {
        header: Header,
        push_id: u64,
        source: String,
        action: PushAction,
        object_pose: Pose2D,
        trajectory_id: u64,
    }
}

impl PushRequest {
    /// The command this request asks for, not grounded yet: its contact and length are empty
    /// (what a refusal of the request echoes in its PushResult).
    pub fn ungrounded(&self) -> PushCommand {
        PushCommand {
            header: self.header.clone(),
            push_id: self.push_id,
            source: self.source.clone(),
            action: self.action.clone(),
            object_pose: self.object_pose.clone(),
            trajectory_id: self.trajectory_id,
            ..Default::default()
        }
    }
}

ros_message! {
    /// nerfpush_msgs/msg/PushCommand: one push for panda_sim.
    PushCommand = "nerfpush_msgs/msg/PushCommand", "msg/PushCommand.msg", deps [Header, PushAction, Point, Pose2D] {
        header: Header,
        push_id: u64,
        source: String,
        action: PushAction,
        contact_point: Point,
        contact_point_object: Point,
        direction: f64,
        length_m: f64,
        object_pose: Pose2D,
        trajectory_id: u64,
        descent_offset_m: f64,
    }
}

ros_message! {
    /// nerfpush_msgs/msg/PushResult: the transition a push produced.
    PushResult = "nerfpush_msgs/msg/PushResult", "msg/PushResult.msg", deps [Header, PushCommand, Pose2D] {
        header: Header,
        push_id: u64,
        command: PushCommand,
        pose_before: Pose2D,
        pose_after: Pose2D,
        pushed_length_m: f64,
        contact: bool,
        squeezed: bool,
        outcome: u8,
        reason: String,
        sim_duration_s: f64,
        wall_s: f64,
    }
}

impl PushResult {
    pub const OUTCOME_OK: u8 = 0;
    pub const OUTCOME_NO_CONTACT: u8 = 1;
    pub const OUTCOME_SQUEEZED: u8 = 2;
    pub const OUTCOME_REFUSED: u8 = 3;
    pub const OUTCOME_OFF_TABLE: u8 = 4;
    pub const OUTCOME_TILTED: u8 = 5;

    /// The name of an outcome constant (`ok`, `no_contact`, `squeezed`, `refused`, `off_table`).
    pub fn outcome_name(code: u8) -> &'static str {
        match code {
            Self::OUTCOME_OK => "ok",
            Self::OUTCOME_NO_CONTACT => "no_contact",
            Self::OUTCOME_SQUEEZED => "squeezed",
            Self::OUTCOME_REFUSED => "refused",
            Self::OUTCOME_OFF_TABLE => "off_table",
            Self::OUTCOME_TILTED => "tilted",
            _ => "unknown",
        }
    }
}

ros_message! {
    /// nerfpush_msgs/msg/ControllerStatus: the MPPI episode's state.
    ControllerStatus = "nerfpush_msgs/msg/ControllerStatus", "msg/ControllerStatus.msg", deps [Header, Pose2D] {
        header: Header,
        episode_id: u64,
        goal: Pose2D,
        pose: Pose2D,
        position_error_m: f64,
        angle_error_rad: f64,
        pushes_used: u32,
        max_pushes: u32,
        state: u8,
        reason: String,
    }
}

impl ControllerStatus {
    pub const IDLE: u8 = 0;
    pub const RUNNING: u8 = 1;
    pub const SUCCEEDED: u8 = 2;
    pub const FAILED: u8 = 3;
    pub const REFUSED: u8 = 4;
    pub const CANCELED: u8 = 5;

    pub fn state_name(state: u8) -> &'static str {
        match state {
            Self::IDLE => "idle",
            Self::RUNNING => "running",
            Self::SUCCEEDED => "succeeded",
            Self::FAILED => "failed",
            Self::REFUSED => "refused",
            Self::CANCELED => "canceled",
            _ => "unknown",
        }
    }
}

ros_message! {
    /// nerfpush_msgs/srv/GetSurface request.
    GetSurfaceRequest = "nerfpush_msgs/srv/GetSurface_Request", "srv/GetSurface.srv" [0], deps [] {
        z: f64,
        tau: f64,
        resolution: u32,
        points: u32,
    }
}

ros_message! {
    /// nerfpush_msgs/srv/GetSurface response.
    GetSurfaceResponse = "nerfpush_msgs/srv/GetSurface_Response", "srv/GetSurface.srv" [1], deps [PolygonStamped, Polygon] {
        success: bool,
        message: String,
        contour: PolygonStamped,
        width_m: f64,
        length_m: f64,
        r_g: f64,
        components: u32,
        elapsed_ms: f64,
        other_loops: Vec<Polygon>,
    }
}

ros_message! {
    /// nerfpush_msgs/srv/PredictBatch request.
    PredictBatchRequest = "nerfpush_msgs/srv/PredictBatch_Request", "srv/PredictBatch.srv" [0], deps [Pose2D, PushAction] {
        model: String,
        states: Vec<Pose2D>,
        actions: Vec<PushAction>,
        with_tip_probabilities: bool,
    }
}

ros_message! {
    /// nerfpush_msgs/srv/PredictBatch response.
    PredictBatchResponse = "nerfpush_msgs/srv/PredictBatch_Response", "srv/PredictBatch.srv" [1], deps [Pose2D] {
        success: bool,
        message: String,
        next_states: Vec<Pose2D>,
        tip_probabilities: Vec<f32>,
    }
}

ros_message! {
    /// nerfpush_msgs/action/PushToGoal goal.
    PushToGoalGoal = "nerfpush_msgs/action/PushToGoal_Goal", "action/PushToGoal.action" [0], deps [Pose2D] {
        goal: Pose2D,
        max_pushes: u32,
        position_tolerance_m: f64,
        angle_tolerance_rad: f64,
    }
}

ros_message! {
    /// nerfpush_msgs/action/PushToGoal result.
    PushToGoalResult = "nerfpush_msgs/action/PushToGoal_Result", "action/PushToGoal.action" [1], deps [Pose2D] {
        state: u8,
        reason: String,
        final_pose: Pose2D,
        position_error_m: f64,
        angle_error_rad: f64,
        pushes_used: u32,
    }
}

ros_message! {
    /// nerfpush_msgs/action/PushToGoal feedback.
    PushToGoalFeedback = "nerfpush_msgs/action/PushToGoal_Feedback", "action/PushToGoal.action" [2], deps [Pose2D] {
        pose: Pose2D,
        position_error_m: f64,
        angle_error_rad: f64,
        pushes_used: u32,
    }
}

pub(crate) fn registry() -> Vec<TypeInfo> {
    vec![
        Time::type_info(),
        Duration::type_info(),
        Header::type_info(),
        StringMsg::type_info(),
        Point::type_info(),
        Point32::type_info(),
        Vector3::type_info(),
        Quaternion::type_info(),
        Pose::type_info(),
        Pose2D::type_info(),
        PoseStamped::type_info(),
        Polygon::type_info(),
        PolygonStamped::type_info(),
        Transform::type_info(),
        TransformStamped::type_info(),
        JointState::type_info(),
        TFMessage::type_info(),
        Clock::type_info(),
        ServiceEventInfo::type_info(),
        UUID::type_info(),
        Log::type_info(),
        ParameterValue::type_info(),
        Parameter::type_info(),
        ParameterEvent::type_info(),
        GoalInfo::type_info(),
        GoalStatus::type_info(),
        GoalStatusArray::type_info(),
        PushAction::type_info(),
        PushRequest::type_info(),
        PushCommand::type_info(),
        PushResult::type_info(),
        ControllerStatus::type_info(),
        GetSurfaceRequest::type_info(),
        GetSurfaceResponse::type_info(),
        PredictBatchRequest::type_info(),
        PredictBatchResponse::type_info(),
        PushToGoalGoal::type_info(),
        PushToGoalResult::type_info(),
        PushToGoalFeedback::type_info(),
    ]
}

// ---- service events (REP 2011's service introspection) ------------------------------------------

/// nerfpush_msgs/srv/PredictBatch_Event: one event of a `/dynamics/predict` call (the request as
/// received, or the response as sent), published on `/dynamics/predict/_service_event` as rcl's
/// service introspection does; rosbag2 records services this way. rosidl derives the type from
/// the service (its hash is [`crate::type_hash`]'s), so it has no `.msg` file of its own.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PredictBatchEvent {
    pub info: ServiceEventInfo,
    /// The request, in a REQUEST_* event (at most one).
    pub request: Vec<PredictBatchRequest>,
    /// The response, in a RESPONSE_* event (at most one).
    pub response: Vec<PredictBatchResponse>,
}

impl crate::Validate for PredictBatchEvent {
    fn validate_at(&self, path: &mut String) -> Result<(), crate::InvalidField> {
        crate::Validate::validate_field(&self.info, path, "info")?;
        crate::Validate::validate_field(&self.request, path, "request")?;
        crate::Validate::validate_field(&self.response, path, "response")
    }

    fn zero_non_finite(&mut self) {
        self.request.zero_non_finite();
        self.response.zero_non_finite();
    }
}

impl RosMessage for PredictBatchEvent {
    const TYPE_NAME: &'static str = "nerfpush_msgs/srv/PredictBatch_Event";

    fn type_info() -> TypeInfo {
        TypeInfo {
            name: Self::TYPE_NAME,
            definition: "service_msgs/ServiceEventInfo info\nPredictBatch_Request[<=1] request\nPredictBatch_Response[<=1] response\n",
            fields: &[("info", "ServiceEventInfo"), ("request", "Vec<PredictBatchRequest>"), ("response", "Vec<PredictBatchResponse>")],
            dependencies: || vec![ServiceEventInfo::type_info(), PredictBatchRequest::type_info(), PredictBatchResponse::type_info()],
        }
    }
}

impl ros2_client::Message for PredictBatchEvent {}

// ---- the action's derived types (rosidl_parser's, for PushToGoal) -------------------------------
// `_FeedbackMessage` travels on `/push_to_goal/_action/feedback`, the `_SendGoal_*` and
// `_GetResult_*` parts in the action's services: their `.msg` text as rosidl derives it, for a
// bag's schema. No structs: ros2-client's action types carry them on the wire.

fn push_to_goal_feedback_message() -> TypeInfo {
    TypeInfo {
        name: "nerfpush_msgs/action/PushToGoal_FeedbackMessage",
        definition: "unique_identifier_msgs/UUID goal_id\nPushToGoal_Feedback feedback\n",
        fields: &[("goal_id", "UUID"), ("feedback", "PushToGoalFeedback")],
        dependencies: || vec![UUID::type_info(), PushToGoalFeedback::type_info()],
    }
}

fn push_to_goal_send_goal_request() -> TypeInfo {
    TypeInfo {
        name: "nerfpush_msgs/action/PushToGoal_SendGoal_Request",
        definition: "unique_identifier_msgs/UUID goal_id\nPushToGoal_Goal goal\n",
        fields: &[("goal_id", "UUID"), ("goal", "PushToGoalGoal")],
        dependencies: || vec![UUID::type_info(), PushToGoalGoal::type_info()],
    }
}

fn push_to_goal_send_goal_response() -> TypeInfo {
    TypeInfo {
        name: "nerfpush_msgs/action/PushToGoal_SendGoal_Response",
        definition: "bool accepted\nbuiltin_interfaces/Time stamp\n",
        fields: &[("accepted", "bool"), ("stamp", "Time")],
        dependencies: || vec![Time::type_info()],
    }
}

fn push_to_goal_get_result_request() -> TypeInfo {
    TypeInfo {
        name: "nerfpush_msgs/action/PushToGoal_GetResult_Request",
        definition: "unique_identifier_msgs/UUID goal_id\n",
        fields: &[("goal_id", "UUID")],
        dependencies: || vec![UUID::type_info()],
    }
}

fn push_to_goal_get_result_response() -> TypeInfo {
    TypeInfo {
        name: "nerfpush_msgs/action/PushToGoal_GetResult_Response",
        definition: "int8 status\nPushToGoal_Result result\n",
        fields: &[("status", "i8"), ("result", "PushToGoalResult")],
        dependencies: || vec![PushToGoalResult::type_info()],
    }
}

/// The types rosidl derives (service events, the action's parts): known to [`crate::lookup`]
/// (for a bag's schema), not part of the registry the type descriptions are built from (those
/// derive them themselves, so their hashes are rosidl's).
pub(crate) fn derived_types() -> Vec<TypeInfo> {
    vec![
        PredictBatchEvent::type_info(),
        push_to_goal_feedback_message(),
        push_to_goal_send_goal_request(),
        push_to_goal_send_goal_response(),
        push_to_goal_get_result_request(),
        push_to_goal_get_result_response(),
    ]
}
