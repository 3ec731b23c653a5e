//! What a live loop waits on when a pass found nothing to do (issue 23: no fixed-period polling).
//! The DDS readers signal new samples through mio (rustdds's readers are `mio::event::Source`s:
//! a socket pair written on each sample, drained by `take`), a parameter change through a
//! `mio::Waker`, iceoryx2 frames through their event listener's file descriptor (a publisher
//! notifies it after every sample); otherwise the loop sleeps until its diagnostics are due.

use std::sync::Arc;
use std::time::Duration;

use mio::{Events, Interest, Poll, Registry, Token, Waker};

/// A poll that nothing wakes still returns after this long (a safety net, not a period).
const LONGEST_WAIT: Duration = Duration::from_secs(1);
const WAKER: Token = Token(usize::MAX);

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

    /// Makes a file descriptor (an iceoryx2 listener's) wake the loop when it is readable. The
    /// descriptor must outlive the poll: it belongs to an input the loop owns beside it.
    pub fn watch_fd(&mut self, fd: std::os::fd::RawFd) -> std::io::Result<()> {
        self.watch(&mut mio::unix::SourceFd(&fd))
    }

    fn registry(&self) -> &Registry {
        self.poll.registry()
    }

    /// What a loop does after a pass with nothing to do: block until a watched input has data,
    /// the waker is woken, or `timeout` (at most a second) passes. An interrupted or failed poll
    /// just returns: the next pass looks anyway.
    pub fn idle(&mut self, timeout: Duration) {
        let _ = self.poll.poll(&mut self.events, Some(timeout.min(LONGEST_WAIT)));
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use inn3d_msgs::sensor_msgs::Image;

    use super::Wakeup;
    use crate::shm::frames::{FramePublisher, FrameSubscriber};

    fn frame() -> Image {
        Image { height: 2, width: 2, encoding: "rgb8".into(), step: 6, data: vec![7; 12], ..Image::default() }
    }

    /// An iceoryx2 frame wakes the poll (well before its one-second safety net), and once its
    /// announcement is consumed the poll waits again instead of returning at once.
    #[test]
    fn an_iceoryx2_frame_wakes_the_poll_and_a_consumed_one_does_not() {
        let service = format!("inn3d/test{}/wakeup", std::process::id());
        let subscriber = FrameSubscriber::new("inn3d_wakeup_sub", &service).unwrap();
        let mut wakeup = Wakeup::new().unwrap();
        wakeup.watch_fd(subscriber.wake_fd()).unwrap();

        // The publisher lives on its own thread (iceoryx2 ports are not Send) until the frame is read.
        let (done, finished) = std::sync::mpsc::channel::<()>();
        let sender = std::thread::spawn(move || {
            let mut publisher = FramePublisher::new("inn3d_wakeup_pub", &service).unwrap();
            std::thread::sleep(Duration::from_millis(100));
            publisher.publish(&frame()).unwrap();
            let _ = finished.recv_timeout(Duration::from_secs(10));
        });
        let start = Instant::now();
        wakeup.idle(Duration::from_secs(5));
        let woken_after = start.elapsed();
        assert!(woken_after < Duration::from_millis(900), "woken after {woken_after:?}, not by the frame");
        subscriber.clear_wakeups().unwrap();
        assert!(subscriber.receive().unwrap().is_some(), "the frame that woke the poll");
        done.send(()).unwrap();
        sender.join().unwrap();

        let start = Instant::now();
        wakeup.idle(Duration::from_millis(300));
        assert!(start.elapsed() >= Duration::from_millis(250), "a consumed announcement woke the poll again");
    }
}
