//! `lifecycle_msgs`: the managed-node (lifecycle) interfaces — State, Transition,
//! TransitionDescription, TransitionEvent and the services ChangeState, GetState,
//! GetAvailableStates and GetAvailableTransitions (Jazzy layouts).
//!
//! The service marker types are in [`srv`]. Requests without fields carry rosidl's
//! `structure_needs_at_least_one_member: u8` (one byte on the wire, as every ROS 2 RMW sends).

use serde::{Deserialize, Serialize};

/// `lifecycle_msgs/msg/State`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct State {
    /// One of the `PRIMARY_STATE_*` / `TRANSITION_STATE_*` constants.
    pub id: u8,
    pub label: String,
}
crate::message!(State, "lifecycle_msgs/msg/State", "interfaces/lifecycle_msgs/msg/State.msg");

impl State {
    pub const PRIMARY_STATE_UNKNOWN: u8 = 0;
    pub const PRIMARY_STATE_UNCONFIGURED: u8 = 1;
    pub const PRIMARY_STATE_INACTIVE: u8 = 2;
    pub const PRIMARY_STATE_ACTIVE: u8 = 3;
    pub const PRIMARY_STATE_FINALIZED: u8 = 4;
    pub const TRANSITION_STATE_CONFIGURING: u8 = 10;
    pub const TRANSITION_STATE_CLEANINGUP: u8 = 11;
    pub const TRANSITION_STATE_SHUTTINGDOWN: u8 = 12;
    pub const TRANSITION_STATE_ACTIVATING: u8 = 13;
    pub const TRANSITION_STATE_DEACTIVATING: u8 = 14;
    pub const TRANSITION_STATE_ERRORPROCESSING: u8 = 15;

    pub fn new(id: u8, label: impl Into<String>) -> Self {
        State { id, label: label.into() }
    }
}

/// `lifecycle_msgs/msg/Transition`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct Transition {
    /// One of the `TRANSITION_*` constants.
    pub id: u8,
    pub label: String,
}
crate::message!(Transition, "lifecycle_msgs/msg/Transition", "interfaces/lifecycle_msgs/msg/Transition.msg");

impl Transition {
    pub const TRANSITION_CREATE: u8 = 0;
    pub const TRANSITION_CONFIGURE: u8 = 1;
    pub const TRANSITION_CLEANUP: u8 = 2;
    pub const TRANSITION_ACTIVATE: u8 = 3;
    pub const TRANSITION_DEACTIVATE: u8 = 4;
    pub const TRANSITION_UNCONFIGURED_SHUTDOWN: u8 = 5;
    pub const TRANSITION_INACTIVE_SHUTDOWN: u8 = 6;
    pub const TRANSITION_ACTIVE_SHUTDOWN: u8 = 7;
    pub const TRANSITION_DESTROY: u8 = 8;
    pub const TRANSITION_ON_CONFIGURE_SUCCESS: u8 = 10;
    pub const TRANSITION_ON_CONFIGURE_FAILURE: u8 = 11;
    pub const TRANSITION_ON_CONFIGURE_ERROR: u8 = 12;
    pub const TRANSITION_ON_CLEANUP_SUCCESS: u8 = 20;
    pub const TRANSITION_ON_CLEANUP_FAILURE: u8 = 21;
    pub const TRANSITION_ON_CLEANUP_ERROR: u8 = 22;
    pub const TRANSITION_ON_ACTIVATE_SUCCESS: u8 = 30;
    pub const TRANSITION_ON_ACTIVATE_FAILURE: u8 = 31;
    pub const TRANSITION_ON_ACTIVATE_ERROR: u8 = 32;
    pub const TRANSITION_ON_DEACTIVATE_SUCCESS: u8 = 40;
    pub const TRANSITION_ON_DEACTIVATE_FAILURE: u8 = 41;
    pub const TRANSITION_ON_DEACTIVATE_ERROR: u8 = 42;
    pub const TRANSITION_ON_SHUTDOWN_SUCCESS: u8 = 50;
    pub const TRANSITION_ON_SHUTDOWN_FAILURE: u8 = 51;
    pub const TRANSITION_ON_SHUTDOWN_ERROR: u8 = 52;
    pub const TRANSITION_ON_ERROR_SUCCESS: u8 = 60;
    pub const TRANSITION_ON_ERROR_FAILURE: u8 = 61;
    pub const TRANSITION_ON_ERROR_ERROR: u8 = 62;
    pub const TRANSITION_CALLBACK_SUCCESS: u8 = 97;
    pub const TRANSITION_CALLBACK_FAILURE: u8 = 98;
    pub const TRANSITION_CALLBACK_ERROR: u8 = 99;

    pub fn new(id: u8, label: impl Into<String>) -> Self {
        Transition { id, label: label.into() }
    }
}

/// `lifecycle_msgs/msg/TransitionDescription`
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct TransitionDescription {
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}
crate::message!(
    TransitionDescription,
    "lifecycle_msgs/msg/TransitionDescription",
    "interfaces/lifecycle_msgs/msg/TransitionDescription.msg"
);

/// `lifecycle_msgs/msg/TransitionEvent` (on `~/transition_event`).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct TransitionEvent {
    /// Nanoseconds.
    pub timestamp: u64,
    pub transition: Transition,
    pub start_state: State,
    pub goal_state: State,
}
crate::message!(
    TransitionEvent,
    "lifecycle_msgs/msg/TransitionEvent",
    "interfaces/lifecycle_msgs/msg/TransitionEvent.msg"
);

/// Request of `lifecycle_msgs/srv/ChangeState`. A non-empty `transition.label` takes
/// precedence over `transition.id` (as in rclcpp: `ros2 service call` leaves the id 0).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct ChangeStateRequest {
    pub transition: Transition,
}

/// Response of `lifecycle_msgs/srv/ChangeState`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct ChangeStateResponse {
    pub success: bool,
}

/// Request of `lifecycle_msgs/srv/GetState` (no fields: rosidl's placeholder byte).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct GetStateRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// Response of `lifecycle_msgs/srv/GetState`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct GetStateResponse {
    pub current_state: State,
}

/// Request of `lifecycle_msgs/srv/GetAvailableStates` (no fields: rosidl's placeholder byte).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct GetAvailableStatesRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// Response of `lifecycle_msgs/srv/GetAvailableStates`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct GetAvailableStatesResponse {
    pub available_states: Vec<State>,
}

/// Request of `lifecycle_msgs/srv/GetAvailableTransitions` (no fields: rosidl's placeholder
/// byte).
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct GetAvailableTransitionsRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// Response of `lifecycle_msgs/srv/GetAvailableTransitions`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq, Eq, Default)]
pub struct GetAvailableTransitionsResponse {
    pub available_transitions: Vec<TransitionDescription>,
}

/// The service types (markers implementing [`crate::Service`]).
pub mod srv {
    pub use super::{
        ChangeStateRequest, ChangeStateResponse, GetAvailableStatesRequest, GetAvailableStatesResponse,
        GetAvailableTransitionsRequest, GetAvailableTransitionsResponse, GetStateRequest, GetStateResponse,
    };

    /// `lifecycle_msgs/srv/ChangeState` (`~/change_state`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct ChangeState;
    crate::service!(
        ChangeState,
        ChangeStateRequest,
        ChangeStateResponse,
        "lifecycle_msgs/srv/ChangeState",
        "interfaces/lifecycle_msgs/srv/ChangeState.srv"
    );

    /// `lifecycle_msgs/srv/GetState` (`~/get_state`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct GetState;
    crate::service!(
        GetState,
        GetStateRequest,
        GetStateResponse,
        "lifecycle_msgs/srv/GetState",
        "interfaces/lifecycle_msgs/srv/GetState.srv"
    );

    /// `lifecycle_msgs/srv/GetAvailableStates` (`~/get_available_states`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct GetAvailableStates;
    crate::service!(
        GetAvailableStates,
        GetAvailableStatesRequest,
        GetAvailableStatesResponse,
        "lifecycle_msgs/srv/GetAvailableStates",
        "interfaces/lifecycle_msgs/srv/GetAvailableStates.srv"
    );

    /// `lifecycle_msgs/srv/GetAvailableTransitions` (`~/get_available_transitions` and
    /// `~/get_transition_graph`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct GetAvailableTransitions;
    crate::service!(
        GetAvailableTransitions,
        GetAvailableTransitionsRequest,
        GetAvailableTransitionsResponse,
        "lifecycle_msgs/srv/GetAvailableTransitions",
        "interfaces/lifecycle_msgs/srv/GetAvailableTransitions.srv"
    );
}
