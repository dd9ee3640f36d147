//! One-way latency of iceoryx2 zero-copy publish/subscribe against a copying
//! Unix-domain socket, for a joint state (256 B) and a full 640×480 RGB-D
//! frame (2.1 MB). Measured as half a ping-pong between two busy-polling
//! threads; the echo side answers with a small message, so the round trip
//! carries the payload once. Zero-copy latency should not grow with size:
//! the frame is loaned uninitialised, as the simulator renders into it, and
//! beside it the zero-filled loan it used before.

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use duqim_shared::msg::{CameraFrameHeader, JointState, MAX_FRAME_BYTES};
use duqim_shared::services;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

/// How the producer gets its sample.
#[derive(Clone, Copy, PartialEq)]
enum Loan {
    /// Uninitialised, as the simulator loans a frame it renders into.
    Uninit,
    /// Zero-filled by iceoryx2 first (`loan_slice`): the cost the simulator
    /// paid before it rendered in place, kept as the baseline.
    Zeroed,
}

/// The ping service: the payload, a byte slice with a frame's header.
type Ping = PortFactory<services::Ipc, [u8], CameraFrameHeader>;
/// The pong service: the sequence number back.
type Pong = PortFactory<services::Ipc, u64, ()>;

/// The two services of one ping-pong.
fn ping_pong(node: &Node<services::Ipc>, prefix: &str) -> (Ping, Pong) {
    let name = |s: &str| ServiceName::new(&format!("{prefix}{s}")).unwrap();
    let ping = node
        .service_builder(&name("ping"))
        .publish_subscribe::<[u8]>()
        .user_header::<CameraFrameHeader>()
        .open_or_create()
        .unwrap();
    let pong = node
        .service_builder(&name("pong"))
        .publish_subscribe::<u64>()
        .open_or_create()
        .unwrap();
    (ping, pong)
}

/// Ping-pong over iceoryx2: `payload` bytes one way (a slice service), 8 back.
fn iceoryx_one_way(c: &mut Criterion, name: &str, payload: usize, loan: Loan) {
    let prefix = format!("bench-ipc-{}-{payload}/", std::process::id());
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(Barrier::new(2));
    let echo = {
        let (prefix, stop, ready) = (prefix.clone(), stop.clone(), ready.clone());
        std::thread::spawn(move || {
            let node = services::node("bench-echo").unwrap();
            let (ping, pong) = ping_pong(&node, &prefix);
            let sub = ping.subscriber_builder().create().unwrap();
            let publ = pong.publisher_builder().create().unwrap();
            ready.wait();
            while !stop.load(Ordering::Relaxed) {
                if let Some(s) = sub.receive().unwrap() {
                    publ.send_copy(s.user_header().seq).unwrap();
                }
            }
        })
    };
    let node = services::node("bench-ping").unwrap();
    let (ping, pong) = ping_pong(&node, &prefix);
    let publ = ping
        .publisher_builder()
        .initial_max_slice_len(payload)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .unwrap();
    let sub = pong.subscriber_builder().create().unwrap();
    ready.wait();
    std::thread::sleep(Duration::from_millis(50));
    let mut seq = 0u64;
    let how = match loan {
        Loan::Uninit => "",
        Loan::Zeroed => ", zero-filled loan",
    };
    c.bench_function(&format!("ipc one-way iceoryx2 {name}{how}"), |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                seq += 1;
                let t = Instant::now();
                // The producer writes into the loaned slice in place (the
                // simulator renders into it); only the header is touched
                // here, the bytes never move.
                if loan == Loan::Uninit {
                    let mut sample = publ.loan_slice_uninit(payload).unwrap();
                    sample.user_header_mut().seq = seq;
                    // SAFETY: the slice lies in a shared-memory segment the
                    // kernel zero-filled when it was mapped, so every byte
                    // holds zeroes or an earlier sample's bytes; the render
                    // that would write them is not what this bench times,
                    // and nothing here reads them.
                    let sample = unsafe { sample.assume_init() };
                    sample.send().unwrap();
                } else {
                    let mut sample = publ.loan_slice(payload).unwrap();
                    sample.user_header_mut().seq = seq;
                    sample.send().unwrap();
                }
                loop {
                    if let Some(r) = sub.receive().unwrap()
                        && *r.payload() == seq
                    {
                        break;
                    }
                }
                total += t.elapsed() / 2;
            }
            total
        })
    });
    stop.store(true, Ordering::Relaxed);
    echo.join().unwrap();
}

/// Ping-pong over a Unix-domain stream socket: the payload is copied through the kernel.
fn socket_one_way(c: &mut Criterion, name: &str, payload: usize) {
    let (mut a, mut b) = UnixStream::pair().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let echo = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; payload];
            while !stop.load(Ordering::Relaxed) {
                if b.read_exact(&mut buf).is_err() {
                    break;
                }
                if b.write_all(&buf[..8]).is_err() {
                    break;
                }
            }
        })
    };
    let data = vec![7u8; payload];
    let mut back = [0u8; 8];
    c.bench_function(&format!("ipc one-way unix socket {name}"), |bch| {
        bch.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t = Instant::now();
                a.write_all(&data).unwrap();
                a.read_exact(&mut back).unwrap();
                total += t.elapsed() / 2;
            }
            total
        })
    });
    stop.store(true, Ordering::Relaxed);
    drop(a);
    echo.join().unwrap();
}

fn ipc(c: &mut Criterion) {
    let state = size_of::<JointState>();
    iceoryx_one_way(c, "joint state 256 B", state, Loan::Uninit);
    socket_one_way(c, "joint state 256 B", state);
    iceoryx_one_way(c, "camera frame 2.1 MB", MAX_FRAME_BYTES, Loan::Uninit);
    iceoryx_one_way(c, "camera frame 2.1 MB", MAX_FRAME_BYTES, Loan::Zeroed);
    socket_one_way(c, "camera frame 2.1 MB", MAX_FRAME_BYTES);
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    targets = ipc
}
criterion_main!(benches);
