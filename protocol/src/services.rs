//! Service names. Every name carries the run id, so two runs on one machine never meet:
//! `shaketable/<run id>/<topic>`.

/// The pipeline's publish–subscribe topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// [`crate::Sensor`], plant → controller (a loop hop).
    Sensor,
    /// [`crate::Drive`], controller → plant (a loop hop).
    Drive,
    /// [`crate::NotchCommand`], detector → controller, recorder.
    Notch,
    /// [`crate::ExcitationCommand`], detector → controller, recorder.
    Excitation,
    /// [`crate::DetectorStatus`], detector → controller, plant, recorder.
    Status,
    /// [`crate::RecorderStatus`], recorder → plant.
    Recorder,
    /// [`crate::PlantTruth`], plant → recorder.
    Truth,
    /// [`crate::CycleRecord`], plant → detector, recorder: the loop's tap.
    Tap,
    /// [`crate::Event`], plant → recorder: trips and degraded modes.
    Events,
    /// [`crate::OperatorCommand`], monitor → plant: a remote stop, a lost host heartbeat.
    Operator,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; 10] = [
        Topic::Sensor,
        Topic::Drive,
        Topic::Notch,
        Topic::Excitation,
        Topic::Status,
        Topic::Recorder,
        Topic::Truth,
        Topic::Tap,
        Topic::Events,
        Topic::Operator,
    ];

    /// The channels of a recording (the tap's contents go to `/sensor` and `/drive`).
    pub const RECORDED: [Topic; 8] = [
        Topic::Sensor,
        Topic::Drive,
        Topic::Notch,
        Topic::Excitation,
        Topic::Status,
        Topic::Recorder,
        Topic::Truth,
        Topic::Events,
    ];

    /// The topic's last name component.
    pub fn as_str(self) -> &'static str {
        match self {
            Topic::Sensor => "sensor",
            Topic::Drive => "drive",
            Topic::Notch => "notch",
            Topic::Excitation => "excitation",
            Topic::Status => "status",
            Topic::Recorder => "recorder",
            Topic::Truth => "truth",
            Topic::Tap => "tap",
            Topic::Events => "events",
            Topic::Operator => "operator",
        }
    }
}

/// The processes of a run (each has one wake-up event service for the `event` wait).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The plant emulator (or the hardware bridge): the loop's clock.
    Plant,
    /// The TVC controller with the notch cascade.
    Controller,
    /// The resonance detector.
    Detector,
    /// The recorder.
    Recorder,
    /// The live view and the remote gateway (Foxglove WebSocket, Zenoh), off the loop.
    Monitor,
}

impl Role {
    /// Every role.
    pub const ALL: [Role; 5] = [
        Role::Plant,
        Role::Controller,
        Role::Detector,
        Role::Recorder,
        Role::Monitor,
    ];

    /// The role's name (also its binary's name).
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant-sim",
            Role::Controller => "controller",
            Role::Detector => "detector",
            Role::Recorder => "recorder",
            Role::Monitor => "monitor",
        }
    }
}

/// `shaketable/<run_id>/<topic>`.
pub fn topic_service(run_id: &str, topic: Topic) -> String {
    format!("shaketable/{run_id}/{}", topic.as_str())
}

/// `shaketable/<run_id>/wake/<role>`: the event a role waits on in `event` mode.
pub fn wake_service(run_id: &str, role: Role) -> String {
    format!("shaketable/{run_id}/wake/{}", role.as_str())
}

/// A run id is a short name of `[A-Za-z0-9_-]`, at most 64 characters.
pub fn valid_run_id(run_id: &str) -> bool {
    !run_id.is_empty()
        && run_id.len() <= 64
        && run_id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}
