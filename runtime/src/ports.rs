//! The iceoryx2 node and the ports of one process, opened as the
//! [`topology`](crate::topology) says: a process asks for a publisher or a subscriber of a
//! message type, and the topic, its quality of service, the subscriber's buffer and the peers
//! to wake all come from the graph. The node also knows which peers the process must see
//! before the first cycle ([`Bus::peers_connected`]).

use std::cell::RefCell;
use std::fmt::Debug;

use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use protocol::services::{Role, topic_service, wake_service};
use protocol::{Message, PROTOCOL_VERSION};

use crate::config::{PipelineConfig, WaitStrategy};
use crate::doorbell::{Bell, DoorbellError, Doorbells};
use crate::topology::Graph;

/// A raw publisher of `T`.
pub type Pub<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;
/// A loaned, not yet written sample of `T`: taken before a deadline, written and sent after.
pub type Loan<T> =
    iceoryx2::sample_mut_uninit::SampleMutUninit<ipc::Service, core::mem::MaybeUninit<T>, ()>;
/// A subscriber of `T`.
pub type Sub<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>;
/// A publish–subscribe service of `T`.
pub type Topical<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
/// An event service.
pub type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;
/// A notifier.
pub type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;
/// A listener.
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// What went wrong opening or using a port; the iceoryx2 error is kept as the source.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    /// The run id cannot be part of a service name.
    #[error("run id {0:?}: use 1 to 64 characters of [A-Za-z0-9_-]")]
    RunId(String),
    /// A node or service name iceoryx2 refuses.
    #[error("name {name:?} refused by iceoryx2")]
    Name {
        /// The name.
        name: String,
    },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node")]
    Node(#[source] iceoryx2::node::NodeCreationFailure),
    /// The topology gives this role no such port.
    #[error("{role} has no {dir} port on {topic} in this run's graph")]
    NotInGraph {
        /// The role.
        role: &'static str,
        /// `publish` or `subscribe`.
        dir: &'static str,
        /// The topic.
        topic: &'static str,
    },
    /// The service exists with another message type.
    #[error(
        "service {service} carries another message type than {type_name} (protocol v{PROTOCOL_VERSION}): \
         the processes of this run were built from different protocol versions"
    )]
    IncompatibleTypes {
        /// The service.
        service: String,
        /// This process's type.
        type_name: &'static str,
    },
    /// Opening the publish–subscribe service failed otherwise.
    #[error("cannot open service {service}")]
    Service {
        /// The service.
        service: String,
        /// Why.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Opening the wake-up event failed.
    #[error("cannot open event service {service}")]
    Event {
        /// The service.
        service: String,
        /// Why.
        #[source]
        source: iceoryx2::service::builder::event::EventOpenOrCreateError,
    },
    /// The publisher could not be created (for a loop topic: another publisher holds it).
    #[error("cannot publish on {service}")]
    Publisher {
        /// The service.
        service: String,
        /// Why.
        #[source]
        source: iceoryx2::port::publisher::PublisherCreateError,
    },
    /// The subscriber could not be created.
    #[error("cannot subscribe to {service}")]
    Subscriber {
        /// The service.
        service: String,
        /// Why.
        #[source]
        source: iceoryx2::port::subscriber::SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("cannot create a notifier")]
    Notifier(#[source] iceoryx2::port::notifier::NotifierCreateError),
    /// A listener could not be created.
    #[error("cannot create a listener")]
    Listener(#[source] iceoryx2::port::listener::ListenerCreateError),
    /// Loaning a sample failed.
    #[error("loan failed")]
    Loan(#[source] LoanError),
    /// Sending failed.
    #[error("send failed")]
    Send(#[source] SendError),
    /// Receiving failed.
    #[error("receive failed")]
    Receive(#[source] ReceiveError),
    /// The doorbells of the `park` strategy could not be set up.
    #[error(transparent)]
    Doorbell(#[from] DoorbellError),
}

/// One opened service the start-up barrier watches: (publishers, subscribers) now, and the
/// counts the graph expects.
struct Watch {
    counts: Box<dyn Fn() -> (usize, usize)>,
    publishers: usize,
    subscribers: usize,
}

/// The iceoryx2 node of one process in one run, with the run's graph.
pub struct Bus {
    /// The node.
    pub node: Node<ipc::Service>,
    run_id: String,
    role: Role,
    graph: Graph,
    waits: [WaitStrategy; Role::ALL.len()],
    /// The run's doorbells, when some role parks.
    doorbells: Option<std::sync::Arc<Doorbells>>,
    watches: RefCell<Vec<Watch>>,
}

impl Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("run_id", &self.run_id)
            .field("role", &self.role)
            .field("graph", &self.graph)
            .finish()
    }
}

fn role_index(r: Role) -> usize {
    Role::ALL.iter().position(|x| *x == r).unwrap_or(0)
}

fn service_name(name: &str) -> Result<ServiceName, PortError> {
    name.try_into().map_err(|_| PortError::Name {
        name: name.to_owned(),
    })
}

impl Bus {
    /// A node for `role` in run `run_id` with the run's `graph`; also removes what dead nodes
    /// of earlier runs left.
    pub fn new(
        run_id: &str,
        role: Role,
        graph: Graph,
        pipeline: &PipelineConfig,
    ) -> Result<Self, PortError> {
        if !protocol::services::valid_run_id(run_id) {
            return Err(PortError::RunId(run_id.to_owned()));
        }
        set_log_level_from_env_or(LogLevel::Error);
        let name = format!("{}-{run_id}", role.as_str());
        let node_name = NodeName::new(&name).map_err(|_| PortError::Name { name: name.clone() })?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(PortError::Node)?;
        let _ = node.try_cleanup_dead_nodes();
        let waits = Role::ALL.map(|r| pipeline.process(r).wait_for(pipeline.mode));
        let doorbells = match waits.contains(&WaitStrategy::Park) {
            true => Some(Doorbells::open(run_id)?),
            false => None,
        };
        Ok(Self {
            node,
            run_id: run_id.to_owned(),
            role,
            graph,
            waits,
            doorbells,
            watches: RefCell::new(Vec::new()),
        })
    }

    /// `role`'s doorbell, when some role of the run parks.
    pub fn doorbell(&self, role: Role) -> Option<Bell> {
        self.doorbells.as_ref().map(|d| d.bell(role))
    }

    /// Removes the doorbell file once every process has it mapped (after the start-up
    /// barrier): the mappings stay, nothing is left behind in `/dev/shm`.
    pub fn unlink_doorbells(&self) {
        if let Some(d) = &self.doorbells {
            d.unlink();
        }
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The run's graph.
    pub fn graph(&self) -> Graph {
        self.graph
    }

    /// Opens (or creates) the service of `T`'s topic. Every process opens it with the same
    /// quality of service (from the topology), so no opener asks for more than the creator
    /// set. One publisher only: a second one is refused.
    fn service<T: Message + ZeroCopySend>(&self) -> Result<Topical<T>, PortError> {
        let name = topic_service(&self.run_id, T::TOPIC);
        let spec = crate::topology::TOPOLOGY
            .iter()
            .find(|t| t.topic == T::TOPIC)
            .expect("every topic is in the topology (its unit test)");
        let max_buffer = spec.subscribers.iter().map(|s| s.buffer).max().unwrap_or(1);
        self.node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(max_buffer)
            .history_size(spec.history)
            .subscriber_max_borrowed_samples(2)
            .max_subscribers(8)
            .max_publishers(1)
            .max_nodes(16)
            .open_or_create()
            .map_err(|e| match e {
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleTypes,
                ) => PortError::IncompatibleTypes {
                    service: name,
                    // SAFETY: reads the name the derive put in.
                    type_name: unsafe { <T as ZeroCopySend>::type_name() },
                },
                source => PortError::Service {
                    service: name,
                    source,
                },
            })
    }

    fn watch<T: Message + ZeroCopySend>(&self, svc: Topical<T>) {
        let expected_subs = self.graph.subscribers(T::TOPIC).count();
        self.watches.borrow_mut().push(Watch {
            counts: Box::new(move || {
                let d = svc.dynamic_config();
                (d.number_of_publishers(), d.number_of_subscribers())
            }),
            publishers: 1,
            subscribers: expected_subs,
        });
    }

    fn not_in_graph<T: Message>(&self, dir: &'static str) -> PortError {
        PortError::NotInGraph {
            role: self.role.as_str(),
            dir,
            topic: T::TOPIC.as_str(),
        }
    }

    /// This role's publisher of `T`, waking every subscriber that waits on it with `event`.
    pub fn publisher<T: Message + ZeroCopySend>(&self) -> Result<Out<T>, PortError> {
        let spec = self
            .graph
            .topic(T::TOPIC)
            .filter(|t| t.publisher == self.role)
            .ok_or_else(|| self.not_in_graph::<T>("publish"))?;
        let svc = self.service::<T>()?;
        let port = svc
            .publisher_builder()
            .max_loaned_samples(4)
            .create()
            .map_err(|source| PortError::Publisher {
                service: topic_service(&self.run_id, T::TOPIC),
                source,
            })?;
        let (mut wakers, mut bells) = (Vec::new(), Vec::new());
        for s in self.graph.subscribers(spec.topic) {
            match (s.waits, self.waits[role_index(s.role)]) {
                (true, WaitStrategy::Event) => wakers.push(notifier(&self.wake(s.role)?)?),
                (true, WaitStrategy::Park) => bells.extend(self.doorbell(s.role)),
                _ => {}
            }
        }
        self.watch(svc);
        Ok(Out {
            port,
            wakers,
            bells,
        })
    }

    /// This role's subscriber of `T`, with the buffer the topology gives it.
    pub fn subscriber<T: Message + ZeroCopySend>(&self) -> Result<In<T>, PortError> {
        let s = self
            .graph
            .subscription(T::TOPIC, self.role)
            .ok_or_else(|| self.not_in_graph::<T>("subscribe"))?;
        let svc = self.service::<T>()?;
        let port = svc
            .subscriber_builder()
            .buffer_size(s.buffer)
            .create()
            .map_err(|source| PortError::Subscriber {
                service: topic_service(&self.run_id, T::TOPIC),
                source,
            })?;
        self.watch(svc);
        Ok(In { port })
    }

    /// Every service this process opened has the publisher and the subscribers the graph
    /// expects (the start-up barrier).
    pub fn peers_connected(&self) -> Result<bool, PortError> {
        Ok(self.watches.borrow().iter().all(|w| {
            let (p, s) = (w.counts)();
            p >= w.publishers && s >= w.subscribers
        }))
    }

    /// Opens (or creates) `role`'s wake-up event service.
    pub fn wake(&self, role: Role) -> Result<EventService, PortError> {
        let name = wake_service(&self.run_id, role);
        self.node
            .service_builder(&service_name(&name)?)
            .event()
            .max_notifiers(8)
            .max_listeners(2)
            .max_nodes(16)
            .open_or_create()
            .map_err(|source| PortError::Event {
                service: name,
                source,
            })
    }
}

/// A publisher that wakes its waiting subscribers after each send.
#[derive(Debug)]
pub struct Out<T: Message + ZeroCopySend> {
    port: Pub<T>,
    wakers: Vec<Notifier>,
    bells: Vec<Bell>,
}

impl<T: Message + ZeroCopySend> Out<T> {
    /// Publishes a copy of `value` and wakes the subscribers waiting on it.
    #[inline]
    pub fn send(&self, value: T) -> Result<(), PortError> {
        self.send_loaned(self.loan()?, value)
    }

    /// Loans a sample to write later (the loan's cost then falls before the deadline).
    #[inline]
    pub fn loan(&self) -> Result<Loan<T>, PortError> {
        self.port.loan_uninit().map_err(PortError::Loan)
    }

    /// Writes `value` into a loaned sample, sends it and wakes the subscribers.
    #[inline]
    pub fn send_loaned(&self, sample: Loan<T>, value: T) -> Result<(), PortError> {
        sample
            .write_payload(value)
            .send()
            .map_err(PortError::Send)?;
        self.wake();
        Ok(())
    }

    /// Wakes the event-waiting subscribers and rings the parking ones' doorbells (no-op
    /// when there is none).
    #[inline]
    pub fn wake(&self) {
        for n in &self.wakers {
            let _ = n.notify();
        }
        for b in &self.bells {
            b.ring();
        }
    }
}

/// A subscriber.
#[derive(Debug)]
pub struct In<T: Message + ZeroCopySend> {
    port: Sub<T>,
}

impl<T: Message + ZeroCopySend> In<T> {
    /// The oldest sample; `None` if there is none.
    #[inline]
    pub fn next(&self) -> Result<Option<T>, PortError> {
        Ok(self.port.receive().map_err(PortError::Receive)?.map(|s| *s))
    }

    /// The newest sample, dropping older ones; `None` if there is none.
    #[inline]
    pub fn latest(&self) -> Result<Option<T>, PortError> {
        let mut last = None;
        while let Some(s) = self.next()? {
            last = Some(s);
        }
        Ok(last)
    }
}

/// A notifier on `role`'s wake-up event.
pub fn notifier(s: &EventService) -> Result<Notifier, PortError> {
    s.notifier_builder().create().map_err(PortError::Notifier)
}

/// This process's listener on its wake-up event.
pub fn listener(s: &EventService) -> Result<Listener, PortError> {
    s.listener_builder().create().map_err(PortError::Listener)
}
