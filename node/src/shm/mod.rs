//! Same-host zero-copy transport over iceoryx2 (DESIGN.md, "iceoryx2"): camera frames in, and
//! frames with their results out, as `[u8]` samples with a `#[repr(C)]` user header
//! ([`layout`]). A subscriber reads a frame where the publisher wrote it (shared memory under
//! `/dev/shm`); the crop samples it in place.
//!
//! Each publisher also notifies an event service of the same name after every sample, so a
//! reader can block until a sample is there ([`ShmSubscriber::wait`]) instead of polling.
//!
//! Every inn3d service is created and opened with the settings below, so whichever process
//! comes first (camera or node) creates it and the other one fits. At start-up a process removes
//! what dead processes left behind (their ports, nodes and shared memory), and a publisher checks
//! that `/dev/shm` has room for its samples: a tmpfs that is too small would fail later, with a
//! SIGBUS in the middle of a write.

pub mod frames;
pub mod layout;
pub mod results;

use std::fmt::Debug;

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// Subscribers a service admits; samples each may queue and hold at once. A node holds a frame
/// until its detections arrive (the sync queue), hence more than one borrowed sample.
pub const MAX_SUBSCRIBERS: usize = 4;
pub const SUBSCRIBER_BUFFER: usize = 2;
pub const SUBSCRIBER_BORROWED: usize = 4;
pub const MAX_PUBLISHERS: usize = 2;
/// Where POSIX shared memory lives on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// Samples a publisher's data segment holds (iceoryx2: subscribers × (buffer + borrowed) +
/// history + the publisher's own loan).
pub const SAMPLES_PER_PUBLISHER: usize = MAX_SUBSCRIBERS * (SUBSCRIBER_BUFFER + SUBSCRIBER_BORROWED) + 1;

#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    #[error(
        "{dir} has {free_mib:.1} MiB free, but publishing {service:?} over iceoryx2 needs {needed_mib:.1} MiB \
         ({samples} samples of {sample_kib:.0} KiB): enlarge it (docker run --shm-size=…, or \
         mount -o remount,size=… {dir}) or send smaller frames"
    )]
    ShmTooSmall { dir: String, service: String, free_mib: f64, needed_mib: f64, samples: usize, sample_kib: f64 },
    #[error("iceoryx2: {what} {service:?}: {error}")]
    Iceoryx { what: &'static str, service: String, error: String },
    #[error("frame_id {0:?} does not fit the frame header (63 bytes at most)")]
    FrameIdTooLong(String),
    #[error("encoding {0:?} cannot be sent over iceoryx2 (rgb8, bgr8, rgba8, bgra8, mono8)")]
    Encoding(String),
    #[error(
        "a results sample with {objects} records of {record_size} bytes in {payload} bytes: not this \
         version's layout (records of {} bytes)",
        size_of::<layout::ObjectRecord>()
    )]
    Records { objects: u32, record_size: u32, payload: usize },
    #[error("{got} bytes of pixels for {height} rows of {step} bytes")]
    Size { got: usize, step: u32, height: u32 },
}

fn iceoryx(what: &'static str, service: &str, error: impl Debug) -> ShmError {
    ShmError::Iceoryx { what, service: service.to_string(), error: format!("{error:?}") }
}

/// An iceoryx2 node named `name`, after removing the stale resources of dead nodes (a crashed
/// camera or node). iceoryx2's own signal handling is off: the process keeps its usual Ctrl-C.
pub fn open_node(name: &str) -> Result<Node<ipc::Service>, ShmError> {
    // Warn would print that no iceoryx2 config file exists (defaults are what we want).
    set_log_level_from_env_or(LogLevel::Error);
    let node_name = NodeName::new(name).map_err(|e| iceoryx("node name", name, e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| iceoryx("creating node", name, e))?;
    let cleanup = node.try_cleanup_dead_nodes();
    if cleanup.cleanups > 0 {
        tracing::info!(nodes = cleanup.cleanups, "removed the iceoryx2 resources of dead processes");
    }
    if cleanup.failed_cleanups > 0 {
        tracing::warn!(nodes = cleanup.failed_cleanups, "could not remove the iceoryx2 resources of dead processes");
    }
    Ok(node)
}

/// Process ids of the dead processes whose iceoryx2 nodes are still registered (their
/// resources not yet removed).
pub fn dead_processes() -> Vec<i32> {
    let mut dead = Vec::new();
    let listed = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state
            && let Some(details) = view.details()
        {
            dead.push(details.process_id().value());
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        tracing::debug!(error = ?e, "listing iceoryx2 nodes failed");
    }
    dead
}

type Factory<H> = PubSubFactory<ipc::Service, [u8], H>;

/// Opens (or creates) the publish-subscribe service `name` with a user header `H`.
fn service<H: Debug + ZeroCopySend>(node: &Node<ipc::Service>, name: &str) -> Result<Factory<H>, ShmError> {
    let service_name = ServiceName::new(name).map_err(|e| iceoryx("service name", name, e))?;
    node.service_builder(&service_name)
        .publish_subscribe::<[u8]>()
        .user_header::<H>()
        .payload_alignment(Alignment::new(8).expect("8 is a power of two"))
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(SUBSCRIBER_BORROWED)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| iceoryx("opening service", name, e))
}

type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// A node named `node_name`, the publish-subscribe service `service_name` and the event
/// service of the same name (wake-ups after each sample): what both ends of a service open.
fn open_service<H: Debug + ZeroCopySend>(
    node_name: &str,
    service_name: &str,
) -> Result<(Node<ipc::Service>, Factory<H>, EventFactory), ShmError> {
    let node = open_node(node_name)?;
    let factory = service::<H>(&node, service_name)?;
    let name = ServiceName::new(service_name).map_err(|e| iceoryx("service name", service_name, e))?;
    let event = node
        .service_builder(&name)
        .event()
        .open_or_create()
        .map_err(|e| iceoryx("opening event service", service_name, e))?;
    Ok((node, factory, event))
}

/// Free bytes of `dir` (None where it cannot be asked).
fn free_bytes(dir: &str) -> Option<u64> {
    let path = std::ffi::CString::new(dir).ok()?;
    let mut stat: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `path` is a NUL-terminated string and `stat` a valid, writable statvfs.
    let rc = unsafe { libc::statvfs(path.as_ptr(), &mut stat) };
    (rc == 0).then(|| stat.f_bavail as u64 * stat.f_frsize as u64)
}

/// Errors when `dir` cannot hold a publisher's samples of `sample_bytes` each.
pub fn check_space(dir: &str, service: &str, sample_bytes: usize) -> Result<(), ShmError> {
    let Some(free) = free_bytes(dir) else { return Ok(()) };
    // Each sample also carries iceoryx2's header and our user header.
    let needed = (SAMPLES_PER_PUBLISHER * (sample_bytes + 512)) as u64;
    if needed > free {
        let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
        return Err(ShmError::ShmTooSmall {
            dir: dir.to_string(),
            service: service.to_string(),
            free_mib: mib(free),
            needed_mib: mib(needed),
            samples: SAMPLES_PER_PUBLISHER,
            sample_kib: sample_bytes as f64 / 1024.0,
        });
    }
    Ok(())
}

/// A publisher of `[u8]` samples with header `H` that grows with its payloads: a payload larger
/// than the current samples makes a new publisher port (subscribers reconnect by themselves).
pub struct ShmPublisher<H: Debug + ZeroCopySend + Copy + Default + 'static> {
    service_name: String,
    factory: Factory<H>,
    publisher: Option<Publisher<ipc::Service, [u8], H>>,
    capacity: usize,
    notifier: Notifier<ipc::Service>,
    _node: Node<ipc::Service>,
}

impl<H: Debug + ZeroCopySend + Copy + Default + 'static> ShmPublisher<H> {
    pub fn new(node_name: &str, service_name: &str) -> Result<Self, ShmError> {
        let (node, factory, event) = open_service::<H>(node_name, service_name)?;
        let notifier = event.notifier_builder().create().map_err(|e| iceoryx("creating notifier", service_name, e))?;
        Ok(ShmPublisher {
            service_name: service_name.to_string(),
            factory,
            publisher: None,
            capacity: 0,
            notifier,
            _node: node,
        })
    }

    pub fn service_name(&self) -> &str {
        &self.service_name
    }

    /// Subscribers connected now.
    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Makes room for payloads of `len` bytes.
    pub fn reserve(&mut self, len: usize) -> Result<(), ShmError> {
        if self.publisher.is_some() && len <= self.capacity {
            return Ok(());
        }
        check_space(SHM_DIR, &self.service_name, len)?;
        self.publisher = None;
        let publisher = self
            .factory
            .publisher_builder()
            .initial_max_slice_len(len.max(1))
            .max_loaned_samples(1)
            .create()
            .map_err(|e| iceoryx("creating publisher", &self.service_name, e))?;
        self.publisher = Some(publisher);
        self.capacity = len;
        Ok(())
    }

    /// Sends a copy of `payload` with `header`: one copy, straight into the loaned sample.
    pub fn publish_copy(&mut self, header: H, payload: &[u8]) -> Result<(), ShmError> {
        self.reserve(payload.len())?;
        let publisher = self.publisher.as_ref().expect("reserved");
        let mut sample = publisher
            .loan_slice_uninit(payload.len())
            .map_err(|e| iceoryx("loaning a sample of", &self.service_name, e))?;
        *sample.user_header_mut() = header;
        let sample = sample.write_from_slice(payload);
        self.send(sample)
    }

    fn send(&self, sample: iceoryx2::sample_mut::SampleMut<ipc::Service, [u8], H>) -> Result<(), ShmError> {
        sample.send().map_err(|e| iceoryx("sending on", &self.service_name, e))?;
        if let Err(e) = self.notifier.notify() {
            tracing::debug!(service = %self.service_name, error = ?e, "wake-up not sent");
        }
        Ok(())
    }

    /// Loans `len` bytes (zeroed) in shared memory, lets `fill` write the payload and return the
    /// header, and sends the sample.
    pub fn publish(&mut self, len: usize, fill: impl FnOnce(&mut [u8]) -> H) -> Result<(), ShmError> {
        self.reserve(len)?;
        let publisher = self.publisher.as_ref().expect("reserved");
        let mut sample =
            publisher.loan_slice(len).map_err(|e| iceoryx("loaning a sample of", &self.service_name, e))?;
        let header = fill(sample.payload_mut());
        *sample.user_header_mut() = header;
        self.send(sample)
    }
}

/// A subscriber of `[u8]` samples with header `H`.
pub struct ShmSubscriber<H: Debug + ZeroCopySend + 'static> {
    service_name: String,
    subscriber: Subscriber<ipc::Service, [u8], H>,
    listener: Listener<ipc::Service>,
    _factory: Factory<H>,
    _node: Node<ipc::Service>,
}

impl<H: Debug + ZeroCopySend + 'static> ShmSubscriber<H> {
    pub fn new(node_name: &str, service_name: &str) -> Result<Self, ShmError> {
        let (node, factory, event) = open_service::<H>(node_name, service_name)?;
        let subscriber = factory
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| iceoryx("creating subscriber", service_name, e))?;
        let listener = event.listener_builder().create().map_err(|e| iceoryx("creating listener", service_name, e))?;
        Ok(ShmSubscriber {
            service_name: service_name.to_string(),
            subscriber,
            listener,
            _factory: factory,
            _node: node,
        })
    }

    pub fn service_name(&self) -> &str {
        &self.service_name
    }

    /// Blocks until a publisher announces a sample or `timeout` passes; true when one did.
    pub fn wait(&self, timeout: std::time::Duration) -> Result<bool, ShmError> {
        let woken =
            self.listener.timed_wait(|_| {}, timeout).map_err(|e| iceoryx("waiting on", &self.service_name, e))?;
        Ok(woken > 0)
    }

    /// The listener's file descriptor: readable when a publisher has announced a sample, so a
    /// poll (`live::Wakeup`) can wait on it beside the DDS readers.
    pub fn wake_fd(&self) -> std::os::fd::RawFd {
        use iceoryx2::prelude::FileDescriptorBased;
        // SAFETY: the number is only registered with a poll, never closed; the listener owns the
        // descriptor for as long as this subscriber lives, and the kernel drops an epoll
        // registration by itself when the descriptor is closed.
        unsafe { self.listener.file_descriptor().native_handle() }
    }

    /// Consumes the announcements waiting on the listener (before the samples are received, so
    /// that a poll on [`ShmSubscriber::wake_fd`] wakes again only for newer ones).
    pub fn clear_wakeups(&self) -> Result<(), ShmError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| iceoryx("clearing the listener of", &self.service_name, e))
    }

    /// The next waiting sample, read in place; None when there is none.
    pub fn receive(&self) -> Result<Option<Sample<ipc::Service, [u8], H>>, ShmError> {
        self.subscriber.receive().map_err(|e| iceoryx("receiving from", &self.service_name, e))
    }
}

/// The default service name of a topic: `inn3d/` and the topic without its leading slash.
pub fn service_for_topic(topic: &str) -> String {
    format!("inn3d/{}", topic.trim_start_matches('/'))
}
