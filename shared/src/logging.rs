//! How every process logs: through `tracing` to stderr, one line per event
//! (time, level, target: the module that logged), at `info` unless `RUST_LOG`
//! says otherwise. The launcher keeps each process's stderr in its own file
//! and names the episode in [`EPISODE_ENV`]; every line then carries that
//! stamp, so the four processes' logs of one episode read side by side.

use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields, format};
use tracing_subscriber::registry::LookupSpan;

/// The environment variable that names the episode a process serves
/// (`<perception>-<family>-<policy>-scene<seed>-run<r>`, as the experiment
/// names its JSON file); set by `scripts/launch.sh` for each episode.
pub const EPISODE_ENV: &str = "DUQIM_EPISODE";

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
        .event_format(Stamped::from_env(format()))
        .init();
}

/// A line format that writes the episode's stamp after the time and before
/// the rest of `inner`'s line; without a stamp, `inner`'s line alone.
pub struct Stamped<F> {
    stamp: Option<String>,
    inner: F,
}

impl<F> Stamped<F> {
    /// The stamp from [`EPISODE_ENV`]; unset, empty or not one printable
    /// word (it would break the line's fields apart), no stamp.
    pub fn from_env(inner: F) -> Self {
        let stamp = std::env::var(EPISODE_ENV).ok().and_then(|s| stamp(&s));
        Self { stamp, inner }
    }
}

/// `episode=<name>` when `name` is one word of printable ASCII.
fn stamp(name: &str) -> Option<String> {
    let word = !name.is_empty() && name.bytes().all(|b| b.is_ascii_graphic());
    word.then(|| format!("episode={name} "))
}

impl<S, N, F> FormatEvent<S, N> for Stamped<F>
where
    S: tracing::Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
    F: FormatEvent<S, N>,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: format::Writer<'_>,
        event: &tracing::Event<'_>,
    ) -> std::fmt::Result {
        if let Some(stamp) = &self.stamp {
            writer.write_str(stamp)?;
        }
        self.inner.format_event(ctx, writer, event)
    }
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

    /// A writer into a shared buffer, for reading lines back.
    #[derive(Clone, Default)]
    struct Buffer(std::sync::Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Buffer {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// The lines two events make under `format`.
    fn lines_with(format: Stamped<format::Format>) -> Vec<String> {
        let buffer = Buffer::default();
        let out = buffer.clone();
        let subscriber = tracing_subscriber::fmt()
            .with_writer(move || out.clone())
            .with_ansi(false)
            .event_format(format)
            .finish();
        tracing::subscriber::with_default(subscriber, || {
            tracing::info!(target: "duqim_test", "first");
            tracing::error!(target: "duqim_test", "second");
        });
        let text = String::from_utf8(buffer.0.lock().unwrap().clone()).unwrap();
        text.lines().map(str::to_owned).collect()
    }

    #[test]
    fn every_line_carries_the_episode_stamp_before_its_level_and_target() {
        let stamped = Stamped {
            stamp: stamp("oracle-hierarchy-baseline-scene904-run0"),
            inner: format(),
        };
        let lines = lines_with(stamped);
        assert_eq!(lines.len(), 2, "{lines:?}");
        for (line, (level, text)) in lines.iter().zip([("INFO", "first"), ("ERROR", "second")]) {
            let at = line
                .find("episode=oracle-hierarchy-baseline-scene904-run0 ")
                .unwrap_or_else(|| panic!("no stamp in {line:?}"));
            let lv = line
                .find(level)
                .unwrap_or_else(|| panic!("no {level} in {line:?}"));
            assert!(at < lv, "the stamp comes before the level: {line:?}");
            assert!(line.ends_with(&format!("duqim_test: {text}")), "{line:?}");
        }
    }

    #[test]
    fn without_a_usable_name_lines_carry_no_stamp() {
        for bad in ["", "two words", "line\nbreak"] {
            assert_eq!(stamp(bad), None, "{bad:?}");
        }
        let lines = lines_with(Stamped {
            stamp: None,
            inner: format(),
        });
        assert_eq!(lines.len(), 2);
        assert!(lines.iter().all(|l| !l.contains("episode=")), "{lines:?}");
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
