//! What a live loop waits on when a pass found nothing to do (issue 23: no fixed-period polling).
//! The DDS readers signal new samples through mio (rustdds's readers are `mio::event::Source`s:
//! a socket pair written on each sample, drained by `take`), a parameter change through a
//! `mio::Waker`; otherwise the loop sleeps until its diagnostics are due. iceoryx2 frames keep
//! a short poll: their iceoryx2 listener (`shm::ShmSubscriber::wait`) is not joined to this poll.

use std::sync::Arc;
use std::time::Duration;

use mio::{Events, Interest, Poll, Registry, Token, Waker};

/// A poll that nothing wakes still returns after this long (a safety net, not a period).
const LONGEST_WAIT: Duration = Duration::from_secs(1);
const WAKER: Token = Token(usize::MAX);
/// How often inputs outside the mio poll (iceoryx2 frames) are polled when idle.
const POLL_PERIOD: Duration = Duration::from_millis(2);

pub struct Wakeup {
    poll: Poll,
    events: Events,
    waker: Arc<Waker>,
    next_token: usize,
}

impl Wakeup {
    pub fn new() -> std::io::Result<Wakeup> {
        let poll = Poll::new()?;
        let waker = Arc::new(Waker::new(poll.registry(), WAKER)?);
        Ok(Wakeup { poll, events: Events::with_capacity(16), waker, next_token: 0 })
    }

    /// Something that wakes the loop from another thread (a parameter service).
    pub fn waker(&self) -> Arc<Waker> {
        self.waker.clone()
    }

    /// Makes `source` (a subscription) wake the loop when it has data.
    pub fn watch(&mut self, source: &mut impl mio::event::Source) -> std::io::Result<()> {
        let token = Token(self.next_token);
        self.next_token += 1;
        self.registry().register(source, token, Interest::READABLE)
    }

    fn registry(&self) -> &Registry {
        self.poll.registry()
    }

    /// What a loop does after a pass with nothing to do: block until a watched input has data,
    /// the waker is woken, or `timeout` (at most a second) passes; when some input is outside the
    /// poll (`polled_inputs`), only sleep until it is worth polling again. An interrupted or failed
    /// poll just returns: the next pass looks anyway.
    pub fn idle(&mut self, timeout: Duration, polled_inputs: bool) {
        if polled_inputs {
            std::thread::sleep(POLL_PERIOD.min(timeout));
        } else {
            let _ = self.poll.poll(&mut self.events, Some(timeout.min(LONGEST_WAIT)));
        }
    }
}
