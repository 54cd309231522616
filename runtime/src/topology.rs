//! The process graph as data: which role publishes each topic, who subscribes with what
//! buffer, who waits on it (and so must be woken when it waits with `event`), and which hops
//! are on the loop. Ports, wake-ups and the start-up barrier are all derived from
//! [`TOPOLOGY`]; `shaketable graph` prints it, and the README's picture is its Mermaid form.
//!
//! The loop's two hops (Sensor, Drive) each have exactly one subscriber: every reader off
//! the loop (detector, recorder, later monitors) gets the cycle from the plant's tap
//! ([`protocol::CycleRecord`]), published once Drive(k) is in, off the critical path.

use protocol::services::{Role, Topic};

use crate::config::{Mode, PipelineConfig};

/// When a topic or a subscription exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum When {
    /// In every run.
    Always,
    /// Only in lockstep mode.
    Lockstep,
}

/// One subscriber of a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Subscription {
    /// The subscribing role.
    pub role: Role,
    /// Its buffer, samples (the oldest is dropped first when it is full).
    pub buffer: usize,
    /// It waits on this topic: a publisher wakes it after each sample when it waits with
    /// `event`.
    pub waits: bool,
    /// When it subscribes.
    pub when: When,
}

/// One topic of the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// The topic.
    pub topic: Topic,
    /// Its only publisher.
    pub publisher: Role,
    /// Its subscribers.
    pub subscribers: &'static [Subscription],
    /// A hop of the control loop (Sensor(k) → Drive(k)): one subscriber, nothing else.
    pub on_loop: bool,
    /// History a late subscriber gets (latest value wins for commands).
    pub history: usize,
    /// When the topic exists.
    pub when: When,
    /// What it carries, for `shaketable graph`.
    pub carries: &'static str,
}

const fn sub(role: Role, buffer: usize, waits: bool) -> Subscription {
    Subscription {
        role,
        buffer,
        waits,
        when: When::Always,
    }
}

/// Room for 0.4 s at 10 kHz: the readers off the loop take every sample.
const STREAM: usize = 4096;
/// Commands and the loop: latest value wins, a few in flight.
const SMALL: usize = 16;
/// The controller's sensor samples: room for a 12.8 ms stall at 10 kHz (this VM stops a
/// process for up to 5 ms), which the controller then steps through with the feedback of
/// every cycle.
const CATCH_UP: usize = 128;

/// The graph of a run.
pub const TOPOLOGY: &[TopicSpec] = &[
    TopicSpec {
        topic: Topic::Sensor,
        publisher: Role::Plant,
        subscribers: &[sub(Role::Controller, CATCH_UP, true)],
        on_loop: true,
        history: 0,
        when: When::Always,
        carries: "Sensor(k): transducers at kT",
    },
    TopicSpec {
        topic: Topic::Drive,
        publisher: Role::Controller,
        subscribers: &[sub(Role::Plant, SMALL, true)],
        on_loop: true,
        history: 0,
        when: When::Always,
        carries: "Drive(k): valve command for [kT, (k+1)T]",
    },
    TopicSpec {
        topic: Topic::Tap,
        publisher: Role::Plant,
        subscribers: &[
            sub(Role::Detector, STREAM, true),
            sub(Role::Recorder, STREAM, true),
            sub(Role::Monitor, STREAM, false),
        ],
        on_loop: false,
        history: 0,
        when: When::Always,
        carries: "CycleRecord(k): Sensor(k), Drive(k), applied drive; after the drive is in",
    },
    TopicSpec {
        topic: Topic::Notch,
        publisher: Role::Detector,
        subscribers: &[
            sub(Role::Controller, SMALL, false),
            sub(Role::Recorder, SMALL, true),
            sub(Role::Monitor, SMALL, false),
        ],
        on_loop: false,
        history: 1,
        when: When::Always,
        carries: "NotchCommand: coefficient set (eq 34), effective cycle",
    },
    TopicSpec {
        topic: Topic::Excitation,
        publisher: Role::Detector,
        subscribers: &[
            sub(Role::Controller, SMALL, false),
            sub(Role::Recorder, SMALL, true),
            sub(Role::Monitor, SMALL, false),
        ],
        on_loop: false,
        history: 1,
        when: When::Always,
        carries: "ExcitationCommand: tone plan (eq 23), effective cycle",
    },
    TopicSpec {
        topic: Topic::Status,
        publisher: Role::Detector,
        subscribers: &[
            Subscription {
                role: Role::Controller,
                buffer: SMALL,
                waits: true,
                when: When::Lockstep,
            },
            sub(Role::Plant, SMALL, false),
            sub(Role::Recorder, STREAM, true),
            sub(Role::Monitor, STREAM, false),
        ],
        on_loop: false,
        history: 1,
        when: When::Always,
        carries: "DetectorStatus: progress and estimates",
    },
    TopicSpec {
        topic: Topic::Truth,
        publisher: Role::Plant,
        subscribers: &[sub(Role::Recorder, 64, true), sub(Role::Monitor, 64, false)],
        on_loop: false,
        history: 0,
        when: When::Always,
        carries: "PlantTruth: resonances, 10 Hz",
    },
    TopicSpec {
        topic: Topic::Events,
        publisher: Role::Plant,
        subscribers: &[sub(Role::Recorder, 64, true), sub(Role::Monitor, 64, false)],
        on_loop: false,
        history: 0,
        when: When::Always,
        carries: "Event: a trip (signal, value, limit, cycle) or a degraded mode",
    },
    TopicSpec {
        topic: Topic::Recorder,
        publisher: Role::Recorder,
        subscribers: &[sub(Role::Plant, SMALL, true)],
        on_loop: false,
        history: 1,
        when: When::Lockstep,
        carries: "RecorderStatus: progress (lockstep back-pressure)",
    },
    TopicSpec {
        topic: Topic::Operator,
        publisher: Role::Monitor,
        subscribers: &[sub(Role::Plant, SMALL, false)],
        on_loop: false,
        history: 0,
        when: When::Always,
        carries: "OperatorCommand: a remote stop or a lost host heartbeat (a named trip)",
    },
];

/// The graph of one run: the roles it starts, its mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Graph {
    /// Lockstep or real time.
    pub mode: Mode,
    /// The recorder runs.
    pub record: bool,
    /// The monitor runs (the live view and the remote gateway), off the loop: it waits on
    /// nothing the loop publishes (it polls), and only the plant reads its operator topic.
    pub monitor: bool,
}

impl Graph {
    /// The graph of a run with `pipeline`.
    pub fn of(pipeline: &PipelineConfig) -> Self {
        Self {
            mode: pipeline.mode,
            record: pipeline.record,
            monitor: pipeline.monitored,
        }
    }

    fn holds(&self, when: When) -> bool {
        match when {
            When::Always => true,
            When::Lockstep => self.mode == Mode::Lockstep,
        }
    }

    /// The role runs in this graph.
    pub fn runs(&self, role: Role) -> bool {
        match role {
            Role::Recorder => self.record,
            Role::Monitor => self.monitor,
            _ => true,
        }
    }

    /// The roles started, in start order (readers first, the clock last).
    pub fn roles(&self) -> Vec<Role> {
        [
            Role::Detector,
            Role::Controller,
            Role::Recorder,
            Role::Monitor,
            Role::Plant,
        ]
        .into_iter()
        .filter(|r| self.runs(*r))
        .collect()
    }

    /// The topic's spec, if the topic exists in this graph.
    pub fn topic(&self, topic: Topic) -> Option<&'static TopicSpec> {
        TOPOLOGY
            .iter()
            .find(|t| t.topic == topic)
            .filter(|t| self.holds(t.when) && self.runs(t.publisher))
    }

    /// The subscriptions of `topic` in this graph.
    pub fn subscribers(&self, topic: Topic) -> impl Iterator<Item = &'static Subscription> + '_ {
        self.topic(topic)
            .into_iter()
            .flat_map(|t| t.subscribers.iter())
            .filter(|s| self.holds(s.when) && self.runs(s.role))
    }

    /// `role`'s subscription to `topic`, if it has one here.
    pub fn subscription(&self, topic: Topic, role: Role) -> Option<&'static Subscription> {
        self.subscribers(topic).find(|s| s.role == role)
    }

    /// The topics `role` publishes here.
    pub fn publishes(&self, role: Role) -> impl Iterator<Item = &'static TopicSpec> + '_ {
        TOPOLOGY
            .iter()
            .filter(move |t| t.publisher == role && self.topic(t.topic).is_some())
    }

    /// The topics `role` subscribes to here.
    pub fn subscribes(&self, role: Role) -> impl Iterator<Item = &'static TopicSpec> + '_ {
        TOPOLOGY
            .iter()
            .filter(move |t| self.subscription(t.topic, role).is_some())
    }

    /// The text form: one line per edge.
    pub fn text(&self) -> String {
        let mut s = String::new();
        for t in TOPOLOGY.iter().filter(|t| self.topic(t.topic).is_some()) {
            for sub in self.subscribers(t.topic) {
                s.push_str(&format!(
                    "{:<10} --{:<10}--> {:<10} buffer {:>4}{}{}   {}\n",
                    t.publisher.as_str(),
                    t.topic.as_str(),
                    sub.role.as_str(),
                    sub.buffer,
                    if sub.waits { ", wakes" } else { "       " },
                    if t.on_loop { ", LOOP" } else { "      " },
                    t.carries,
                ));
            }
        }
        s
    }

    /// The Mermaid form (a `flowchart LR`): loop hops drawn thick.
    pub fn mermaid(&self) -> String {
        let mut s = String::from("flowchart LR\n");
        for r in self.roles() {
            s.push_str(&format!("    {}[{}]\n", node_id(r), r.as_str()));
        }
        for t in TOPOLOGY.iter().filter(|t| self.topic(t.topic).is_some()) {
            for sub in self.subscribers(t.topic) {
                let arrow = if t.on_loop { "==>" } else { "-->" };
                s.push_str(&format!(
                    "    {} {arrow}|{}| {}\n",
                    node_id(t.publisher),
                    t.topic.as_str(),
                    node_id(sub.role)
                ));
            }
        }
        s
    }

    /// The DOT form (Graphviz).
    pub fn dot(&self) -> String {
        let mut s = String::from("digraph shaketable {\n    rankdir=LR;\n");
        for t in TOPOLOGY.iter().filter(|t| self.topic(t.topic).is_some()) {
            for sub in self.subscribers(t.topic) {
                s.push_str(&format!(
                    "    \"{}\" -> \"{}\" [label=\"{}\"{}];\n",
                    t.publisher.as_str(),
                    sub.role.as_str(),
                    t.topic.as_str(),
                    if t.on_loop { ", penwidth=3" } else { "" }
                ));
            }
        }
        s.push_str("}\n");
        s
    }
}

fn node_id(r: Role) -> &'static str {
    match r {
        Role::Plant => "plant",
        Role::Controller => "controller",
        Role::Detector => "detector",
        Role::Recorder => "recorder",
        Role::Monitor => "monitor",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graphs() -> Vec<Graph> {
        let mut v = Vec::new();
        for mode in [Mode::Realtime, Mode::Lockstep] {
            for record in [false, true] {
                for monitor in [false, true] {
                    v.push(Graph {
                        mode,
                        record,
                        monitor,
                    });
                }
            }
        }
        v
    }

    #[test]
    fn every_topic_is_declared_once_and_every_loop_hop_has_one_subscriber() {
        for t in Topic::ALL {
            assert_eq!(TOPOLOGY.iter().filter(|s| s.topic == t).count(), 1, "{t:?}");
        }
        for g in graphs() {
            for t in TOPOLOGY.iter().filter(|t| t.on_loop) {
                assert_eq!(g.subscribers(t.topic).count(), 1, "{:?} in {g:?}", t.topic);
            }
        }
    }

    #[test]
    fn the_loop_is_plant_to_controller_and_back() {
        let g = Graph {
            mode: Mode::Realtime,
            record: true,
            monitor: true,
        };
        let hops: Vec<(Role, Role)> = TOPOLOGY
            .iter()
            .filter(|t| t.on_loop)
            .map(|t| (t.publisher, g.subscribers(t.topic).next().unwrap().role))
            .collect();
        assert_eq!(
            hops,
            vec![
                (Role::Plant, Role::Controller),
                (Role::Controller, Role::Plant)
            ]
        );
    }

    #[test]
    fn without_the_recorder_nothing_names_it() {
        let g = Graph {
            mode: Mode::Lockstep,
            record: false,
            monitor: false,
        };
        assert!(!g.roles().contains(&Role::Recorder));
        assert!(g.topic(Topic::Recorder).is_none());
        for t in TOPOLOGY {
            assert!(g.subscription(t.topic, Role::Recorder).is_none());
        }
        // Lockstep: the controller waits on the detector's status; real time: it does not.
        assert!(g.subscription(Topic::Status, Role::Controller).is_some());
        let rt = Graph {
            mode: Mode::Realtime,
            record: false,
            monitor: false,
        };
        assert!(rt.subscription(Topic::Status, Role::Controller).is_none());
    }

    #[test]
    fn text_and_mermaid_name_every_edge() {
        let g = Graph {
            mode: Mode::Lockstep,
            record: true,
            monitor: true,
        };
        let edges: usize = TOPOLOGY
            .iter()
            .map(|t| g.subscribers(t.topic).count())
            .sum();
        assert_eq!(g.text().lines().count(), edges);
        assert_eq!(
            g.mermaid().matches("-->").count() + g.mermaid().matches("==>").count(),
            edges
        );
        assert_eq!(g.dot().matches("->").count(), edges);
    }
}
