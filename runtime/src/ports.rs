//! The iceoryx2 node, services and ports of one process. Every process opens each service
//! through [`Bus::topic`], so all agree on its quality of service: an opener's requirements
//! never exceed what the creator set.

use std::fmt::Debug;

use anyhow::Context;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use protocol::PROTOCOL_VERSION;
use protocol::services::{Role, Topic, topic_service, wake_service};

/// A publisher of `T`.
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

/// Quality of service of a topic.
#[derive(Debug, Clone, Copy)]
struct Qos {
    max_buffer: usize,
    history: usize,
}

fn qos(topic: Topic) -> Qos {
    match topic {
        // The recorder and the detector take every sample: room for 0.4 s at 10 kHz.
        Topic::Sensor | Topic::Drive | Topic::Status | Topic::Recorder | Topic::Truth => Qos {
            max_buffer: 4096,
            history: 1,
        },
        // Latest value wins; history 1 lets a late subscriber have the last one.
        Topic::Notch | Topic::Excitation => Qos {
            max_buffer: 16,
            history: 1,
        },
    }
}

/// The iceoryx2 node of one process in one run.
#[derive(Debug)]
pub struct Bus {
    /// The node.
    pub node: Node<ipc::Service>,
    run_id: String,
}

impl Bus {
    /// A node for `role` in run `run_id`; also removes what dead nodes of earlier runs left.
    pub fn new(run_id: &str, role: Role) -> anyhow::Result<Self> {
        anyhow::ensure!(
            protocol::services::valid_run_id(run_id),
            "run id {run_id:?}: use 1 to 64 characters of [A-Za-z0-9_-]"
        );
        set_log_level_from_env_or(LogLevel::Error);
        let name = NodeName::new(&format!("{}-{run_id}", role.as_str()))
            .map_err(|e| anyhow::anyhow!("node name: {e:?}"))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| anyhow::anyhow!("cannot create the iceoryx2 node: {e:?}"))?;
        let _ = node.try_cleanup_dead_nodes();
        Ok(Self {
            node,
            run_id: run_id.to_owned(),
        })
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// Opens (or creates) the service of `topic` carrying `T`. A service of the same name
    /// with another type (another protocol version) is refused with a clear error.
    pub fn topic<T: Debug + ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> anyhow::Result<Topical<T>> {
        let name = topic_service(&self.run_id, topic);
        let q = qos(topic);
        let service_name: ServiceName = name
            .as_str()
            .try_into()
            .map_err(|e| anyhow::anyhow!("service name {name}: {e:?}"))?;
        let r = self
            .node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(q.max_buffer)
            .history_size(q.history)
            .subscriber_max_borrowed_samples(2)
            .max_subscribers(8)
            .max_publishers(2)
            .max_nodes(16)
            .open_or_create();
        r.map_err(|e| match e {
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes,
            ) => anyhow::anyhow!(
                "service {name} carries another message type than {} (protocol v{PROTOCOL_VERSION}): \
                 the processes of this run were built from different protocol versions",
                // SAFETY: reads the name the derive put in.
                unsafe { <T as ZeroCopySend>::type_name() }
            ),
            other => anyhow::anyhow!("cannot open service {name}: {other:?}"),
        })
    }

    /// Opens (or creates) `role`'s wake-up event service.
    pub fn wake(&self, role: Role) -> anyhow::Result<EventService> {
        let name = wake_service(&self.run_id, role);
        let service_name: ServiceName = name
            .as_str()
            .try_into()
            .map_err(|e| anyhow::anyhow!("service name {name}: {e:?}"))?;
        self.node
            .service_builder(&service_name)
            .event()
            .max_notifiers(8)
            .max_listeners(2)
            .max_nodes(16)
            .open_or_create()
            .map_err(|e| anyhow::anyhow!("cannot open event service {name}: {e:?}"))
    }
}

/// A publisher on `topic`.
pub fn publisher<T: Debug + ZeroCopySend + 'static>(s: &Topical<T>) -> anyhow::Result<Pub<T>> {
    s.publisher_builder()
        .max_loaned_samples(4)
        .create()
        .map_err(|e| anyhow::anyhow!("cannot create a publisher: {e:?}"))
}

/// A subscriber on `topic` holding up to `buffer` samples (the oldest is dropped first).
pub fn subscriber<T: Debug + ZeroCopySend + 'static>(
    s: &Topical<T>,
    buffer: usize,
) -> anyhow::Result<Sub<T>> {
    s.subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| anyhow::anyhow!("cannot create a subscriber: {e:?}"))
}

/// Publishes a copy of `value` (a fixed-size copy into the loaned shared-memory sample).
#[inline]
pub fn send<T: Debug + ZeroCopySend + Copy + 'static>(p: &Pub<T>, value: T) -> anyhow::Result<()> {
    send_loaned(loan(p)?, value)
}

/// Loans a sample to write later (the loan's cost then falls before the deadline).
pub fn loan<T: Debug + ZeroCopySend + Copy + 'static>(p: &Pub<T>) -> anyhow::Result<Loan<T>> {
    p.loan_uninit()
        .map_err(|e| anyhow::anyhow!("loan failed: {e:?}"))
}

/// Writes `value` into a loaned sample and sends it.
pub fn send_loaned<T: Debug + ZeroCopySend + Copy + 'static>(
    sample: Loan<T>,
    value: T,
) -> anyhow::Result<()> {
    sample
        .write_payload(value)
        .send()
        .map_err(|e| anyhow::anyhow!("send failed: {e:?}"))?;
    Ok(())
}

/// The newest sample in `sub`, dropping older ones; `None` if there is none.
#[inline]
pub fn latest<T: Debug + ZeroCopySend + Copy + 'static>(sub: &Sub<T>) -> anyhow::Result<Option<T>> {
    let mut last = None;
    while let Some(s) = sub
        .receive()
        .map_err(|e| anyhow::anyhow!("receive failed: {e:?}"))?
    {
        last = Some(*s);
    }
    Ok(last)
}

/// The oldest sample in `sub`; `None` if there is none.
#[inline]
pub fn next<T: Debug + ZeroCopySend + Copy + 'static>(sub: &Sub<T>) -> anyhow::Result<Option<T>> {
    Ok(sub
        .receive()
        .map_err(|e| anyhow::anyhow!("receive failed: {e:?}"))?
        .map(|s| *s))
}

/// Number of (publishers, subscribers) of a topic.
pub fn counts<T: Debug + ZeroCopySend + 'static>(s: &Topical<T>) -> (usize, usize) {
    let d = s.dynamic_config();
    (d.number_of_publishers(), d.number_of_subscribers())
}

/// A notifier on `role`'s wake-up event.
pub fn notifier(s: &EventService) -> anyhow::Result<Notifier> {
    s.notifier_builder()
        .create()
        .with_context(|| "cannot create a notifier")
}

/// This process's listener on its wake-up event.
pub fn listener(s: &EventService) -> anyhow::Result<Listener> {
    s.listener_builder()
        .create()
        .with_context(|| "cannot create a listener")
}
