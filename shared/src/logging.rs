//! How every process logs: through `tracing` to stderr, one line per event
//! (time, level, target: the module that logged), at `info` unless `RUST_LOG`
//! says otherwise. The launcher keeps each process's stderr in its own file.

/// Installs the subscriber; call once, first thing in `main`.
pub fn init() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Colours only on a terminal: log files stay plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .init();
}

/// An event that a real-time loop hands to [`OffPathLog`] to be logged.
pub trait Logged: Send + 'static {
    /// Writes it (through `tracing`), on the logging thread.
    fn log(&self);
}

/// A thread that logs what a real-time loop hands it through a bounded
/// lock-free queue (heapless's single-producer, single-consumer ring), so
/// the loop never waits on stderr: [`OffPathLog::push`] neither locks nor
/// allocates, and a full queue drops the event and counts it rather than
/// wait. Dropping the log drains what is queued and joins the thread.
pub struct OffPathLog<T: Logged, const N: usize> {
    producer: heapless::spsc::Producer<'static, T>,
    dropped: u64,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl<T: Logged, const N: usize> OffPathLog<T, N> {
    /// How long the thread sleeps when the queue is empty.
    const NAP: std::time::Duration = std::time::Duration::from_millis(5);

    /// Starts the thread, named `name`. A thread that cannot start leaves
    /// the events queued, then dropped and counted (logging is not worth
    /// stopping a controller for).
    pub fn start(name: &str) -> Self {
        use std::sync::atomic::Ordering;
        // One queue a log, for the life of the process: leaked once at start
        // so that both threads may hold an end of it.
        let queue: &'static mut heapless::spsc::Queue<T, N> =
            Box::leak(Box::new(heapless::spsc::Queue::new()));
        let (producer, mut consumer) = queue.split();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                // Started by a real-time loop: writing logs must not preempt it.
                crate::sched::normal();
                loop {
                    let done = flag.load(Ordering::Acquire);
                    while let Some(event) = consumer.dequeue() {
                        event.log();
                    }
                    if done {
                        break;
                    }
                    std::thread::sleep(Self::NAP);
                }
            })
            .ok();
        Self {
            producer,
            dropped: 0,
            stop,
            thread,
        }
    }

    /// Hands `event` over; lock- and allocation-free.
    pub fn push(&mut self, event: T) {
        if self.producer.enqueue(event).is_err() {
            self.dropped += 1;
        }
    }

    /// Events dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

impl<T: Logged, const N: usize> Drop for OffPathLog<T, N> {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    static SEEN: Mutex<Vec<u32>> = Mutex::new(Vec::new());

    struct Event(u32);

    impl Logged for Event {
        fn log(&self) {
            SEEN.lock().unwrap().push(self.0);
        }
    }

    #[test]
    fn every_event_pushed_is_logged_in_order_by_the_time_the_log_is_dropped() {
        let mut log = OffPathLog::<Event, 8>::start("test-log");
        for i in 0..5 {
            log.push(Event(i));
        }
        drop(log);
        assert_eq!(*SEEN.lock().unwrap(), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn a_full_queue_drops_and_counts_instead_of_waiting() {
        struct Slow;
        impl Logged for Slow {
            fn log(&self) {
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
        }
        let mut log = OffPathLog::<Slow, 4>::start("test-slow");
        // A 4-slot ring holds 3; the thread takes at most one a 200 ms.
        for _ in 0..20 {
            log.push(Slow);
        }
        assert!(log.dropped() >= 15, "dropped {}", log.dropped());
    }
}
