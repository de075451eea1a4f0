//! The crate's error type.

/// Everything that can go wrong in the simulator. Variants carry the values that caused them.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A body/object name that the scene does not contain.
    #[error("unknown object `{name}`; known objects: {known:?}")]
    UnknownObject {
        /// The name asked for.
        name: String,
        /// The names the scene knows.
        known: Vec<String>,
    },
    /// A camera name that the scene does not contain.
    #[error("unknown camera `{name}`; known cameras: {known:?}")]
    UnknownCamera {
        /// The name asked for.
        name: String,
        /// The cameras the scene has.
        known: Vec<String>,
    },
    /// A task family that does not exist.
    #[error("unknown task family `{name}`; known families: {known:?}")]
    UnknownTaskFamily {
        /// The family asked for.
        name: String,
        /// The families that exist.
        known: Vec<String>,
    },
    /// A task id outside the family's range.
    #[error("task id {task_id} out of range for `{family}` (it has {count} tasks)")]
    TaskIdOutOfRange {
        /// The family.
        family: String,
        /// The id asked for.
        task_id: usize,
        /// How many tasks the family has.
        count: usize,
    },
    /// IK found no joint configuration for a pose.
    #[error("target pose is unreachable: {detail}")]
    Unreachable {
        /// Residual errors of the best attempt.
        detail: String,
    },
    /// An argument with the wrong shape or value (NaN, empty, wrong length...).
    #[error("invalid argument `{name}`: {detail}")]
    InvalidArgument {
        /// The parameter.
        name: &'static str,
        /// What is wrong with it.
        detail: String,
    },
    /// The URDF could not be parsed or lacks the expected chain.
    #[error("robot description error: {0}")]
    Urdf(String),
    /// MuJoCo rejected the generated model.
    #[error("MuJoCo model error: {0}")]
    Model(String),
    /// Offscreen rendering failed (EGL missing, context creation failed...).
    #[error("rendering failed: {0}; offscreen rendering needs Mesa EGL (scripts/setup_mujoco.sh installs it)")]
    Render(String),
    /// No task was loaded yet; call `reset` first.
    #[error("no task loaded; call Sim::reset first")]
    NoTask,
    /// Writing a file failed.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Encoding a video or image failed.
    #[error("encoding failed: {0}")]
    Encode(String),
    /// A motion stopped early because its interrupt check fired (the caller cancelled).
    #[error("motion interrupted after {control_steps} control steps")]
    Interrupted {
        /// Control steps run before the interrupt.
        control_steps: usize,
    },
    /// A connector spec such as `tabletop/pick_place/3:7` could not be parsed.
    #[error("invalid sim spec `{spec}`: {reason}; expected FAMILY[/TASK][:SEED], e.g. tabletop/pick_place/3:7")]
    InvalidSpec {
        /// The text given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The simulator thread of a connector is gone (it panicked or was shut down).
    #[error("the simulator thread has stopped: {0}")]
    Stopped(String),
}

/// Result alias for the crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
