//! The `lifecycle_msgs` and `diagnostic_msgs` parts of the `msg_fields` and `cdr_bytes` checks:
//! their constants and the values encoded against rosbags.

use gap_msgs::Message;
use gap_msgs::builtin_interfaces::Time;
use gap_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use gap_msgs::lifecycle_msgs::*;
use gap_msgs::std_msgs::Header;

use crate::cdr_bytes::{Case, case};

/// (type name, its constants as (name, value text)) for `rust_constants_match_msg_text`.
pub fn constants() -> Vec<(&'static str, Vec<(&'static str, String)>)> {
    let s = |v: u8| v.to_string();
    vec![
        (
            <State as Message>::TYPE_NAME,
            vec![
                ("PRIMARY_STATE_UNKNOWN", s(State::PRIMARY_STATE_UNKNOWN)),
                ("PRIMARY_STATE_UNCONFIGURED", s(State::PRIMARY_STATE_UNCONFIGURED)),
                ("PRIMARY_STATE_INACTIVE", s(State::PRIMARY_STATE_INACTIVE)),
                ("PRIMARY_STATE_ACTIVE", s(State::PRIMARY_STATE_ACTIVE)),
                ("PRIMARY_STATE_FINALIZED", s(State::PRIMARY_STATE_FINALIZED)),
                ("TRANSITION_STATE_CONFIGURING", s(State::TRANSITION_STATE_CONFIGURING)),
                ("TRANSITION_STATE_CLEANINGUP", s(State::TRANSITION_STATE_CLEANINGUP)),
                ("TRANSITION_STATE_SHUTTINGDOWN", s(State::TRANSITION_STATE_SHUTTINGDOWN)),
                ("TRANSITION_STATE_ACTIVATING", s(State::TRANSITION_STATE_ACTIVATING)),
                ("TRANSITION_STATE_DEACTIVATING", s(State::TRANSITION_STATE_DEACTIVATING)),
                ("TRANSITION_STATE_ERRORPROCESSING", s(State::TRANSITION_STATE_ERRORPROCESSING)),
            ],
        ),
        (
            <Transition as Message>::TYPE_NAME,
            vec![
                ("TRANSITION_CREATE", s(Transition::TRANSITION_CREATE)),
                ("TRANSITION_CONFIGURE", s(Transition::TRANSITION_CONFIGURE)),
                ("TRANSITION_CLEANUP", s(Transition::TRANSITION_CLEANUP)),
                ("TRANSITION_ACTIVATE", s(Transition::TRANSITION_ACTIVATE)),
                ("TRANSITION_DEACTIVATE", s(Transition::TRANSITION_DEACTIVATE)),
                ("TRANSITION_UNCONFIGURED_SHUTDOWN", s(Transition::TRANSITION_UNCONFIGURED_SHUTDOWN)),
                ("TRANSITION_INACTIVE_SHUTDOWN", s(Transition::TRANSITION_INACTIVE_SHUTDOWN)),
                ("TRANSITION_ACTIVE_SHUTDOWN", s(Transition::TRANSITION_ACTIVE_SHUTDOWN)),
                ("TRANSITION_DESTROY", s(Transition::TRANSITION_DESTROY)),
                ("TRANSITION_ON_CONFIGURE_SUCCESS", s(Transition::TRANSITION_ON_CONFIGURE_SUCCESS)),
                ("TRANSITION_ON_CONFIGURE_FAILURE", s(Transition::TRANSITION_ON_CONFIGURE_FAILURE)),
                ("TRANSITION_ON_CONFIGURE_ERROR", s(Transition::TRANSITION_ON_CONFIGURE_ERROR)),
                ("TRANSITION_ON_CLEANUP_SUCCESS", s(Transition::TRANSITION_ON_CLEANUP_SUCCESS)),
                ("TRANSITION_ON_CLEANUP_FAILURE", s(Transition::TRANSITION_ON_CLEANUP_FAILURE)),
                ("TRANSITION_ON_CLEANUP_ERROR", s(Transition::TRANSITION_ON_CLEANUP_ERROR)),
                ("TRANSITION_ON_ACTIVATE_SUCCESS", s(Transition::TRANSITION_ON_ACTIVATE_SUCCESS)),
                ("TRANSITION_ON_ACTIVATE_FAILURE", s(Transition::TRANSITION_ON_ACTIVATE_FAILURE)),
                ("TRANSITION_ON_ACTIVATE_ERROR", s(Transition::TRANSITION_ON_ACTIVATE_ERROR)),
                ("TRANSITION_ON_DEACTIVATE_SUCCESS", s(Transition::TRANSITION_ON_DEACTIVATE_SUCCESS)),
                ("TRANSITION_ON_DEACTIVATE_FAILURE", s(Transition::TRANSITION_ON_DEACTIVATE_FAILURE)),
                ("TRANSITION_ON_DEACTIVATE_ERROR", s(Transition::TRANSITION_ON_DEACTIVATE_ERROR)),
                ("TRANSITION_ON_SHUTDOWN_SUCCESS", s(Transition::TRANSITION_ON_SHUTDOWN_SUCCESS)),
                ("TRANSITION_ON_SHUTDOWN_FAILURE", s(Transition::TRANSITION_ON_SHUTDOWN_FAILURE)),
                ("TRANSITION_ON_SHUTDOWN_ERROR", s(Transition::TRANSITION_ON_SHUTDOWN_ERROR)),
                ("TRANSITION_ON_ERROR_SUCCESS", s(Transition::TRANSITION_ON_ERROR_SUCCESS)),
                ("TRANSITION_ON_ERROR_FAILURE", s(Transition::TRANSITION_ON_ERROR_FAILURE)),
                ("TRANSITION_ON_ERROR_ERROR", s(Transition::TRANSITION_ON_ERROR_ERROR)),
                ("TRANSITION_CALLBACK_SUCCESS", s(Transition::TRANSITION_CALLBACK_SUCCESS)),
                ("TRANSITION_CALLBACK_FAILURE", s(Transition::TRANSITION_CALLBACK_FAILURE)),
                ("TRANSITION_CALLBACK_ERROR", s(Transition::TRANSITION_CALLBACK_ERROR)),
            ],
        ),
        (
            <DiagnosticStatus as Message>::TYPE_NAME,
            vec![
                ("OK", s(DiagnosticStatus::OK)),
                ("WARN", s(DiagnosticStatus::WARN)),
                ("ERROR", s(DiagnosticStatus::ERROR)),
                ("STALE", s(DiagnosticStatus::STALE)),
            ],
        ),
    ]
}

fn state(id: u8, label: &str) -> State {
    State::new(id, label)
}

fn description(id: u8, label: &str, start: (u8, &str), goal: (u8, &str)) -> TransitionDescription {
    TransitionDescription {
        transition: Transition::new(id, label),
        start_state: state(start.0, start.1),
        goal_state: state(goal.0, goal.1),
    }
}

fn status(level: u8, name: &str, values: &[(&str, &str)]) -> DiagnosticStatus {
    DiagnosticStatus {
        level,
        name: name.into(),
        message: format!("level {level}"),
        hardware_id: "fr3-0042".into(),
        values: values.iter().map(|(k, v)| KeyValue::new(*k, v)).collect(),
    }
}

/// The values checked byte for byte against rosbags.
pub fn cases() -> Vec<Case> {
    let configure = description(1, "configure", (1, "unconfigured"), (10, "configuring"));
    vec![
        case(state(State::PRIMARY_STATE_ACTIVE, "active")),
        case(Transition::new(Transition::TRANSITION_ACTIVE_SHUTDOWN, "shutdown")),
        case(configure.clone()),
        case(TransitionEvent {
            timestamp: 1_700_000_123_456_789_012,
            transition: Transition::new(Transition::TRANSITION_ON_CONFIGURE_SUCCESS, "transition_success"),
            start_state: state(10, "configuring"),
            goal_state: state(2, "inactive"),
        }),
        case(ChangeStateRequest { transition: Transition::new(0, "configure") }),
        case(ChangeStateResponse { success: true }),
        case(GetStateRequest::default()),
        case(GetStateResponse { current_state: state(13, "activating") }),
        case(GetAvailableStatesRequest::default()),
        case(GetAvailableStatesResponse { available_states: vec![state(0, "unknown"), state(15, "errorprocessing")] }),
        case(GetAvailableTransitionsRequest::default()),
        case(GetAvailableTransitionsResponse {
            available_transitions: vec![
                configure,
                description(5, "shutdown", (1, "unconfigured"), (12, "shuttingdown")),
            ],
        }),
        case(GetAvailableTransitionsResponse::default()),
        case(KeyValue::new("calls served", 17)),
        case(status(DiagnosticStatus::WARN, "gap_tool_server: tool calls", &[("calls served", "3"), ("", "")])),
        case(DiagnosticArray {
            header: Header { stamp: Time { sec: 5, nanosec: 6 }, frame_id: String::new() },
            status: vec![
                status(DiagnosticStatus::OK, "robot1/sim_node: joint_states rate", &[("rate_hz", "100.0")]),
                status(DiagnosticStatus::STALE, "", &[]),
            ],
        }),
    ]
}
