//! Every iceoryx2 service of the system: versioned name, payload type and QoS.
//!
//! A [`ServiceSpec`] carries its payload type (and user header) as type
//! parameters, so opening a service with the wrong type does not compile:
//! `publisher(&node, prefix, &PANDA_STATE)` can only give a
//! `Publisher<Ipc, JointState, ()>`. Processes open ports only through the
//! helpers here, so every side asks for the same QoS (iceoryx2 refuses to
//! open a service with other settings). A layout change to a payload bumps
//! the `v1` in its name. `prefix` namespaces a whole system (e.g. one per
//! parallel experiment or test); production uses `""`.

use core::fmt::Debug;
use core::marker::PhantomData;

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::error::{Error, Result};
use crate::msg::{
    CameraFrameHeader, CameraRequest, ClockGrant, ClockHeld, ControllerStatus, FrameRefusal,
    GraspMapHeader, GripperCommand, GroundTruth, JointState, MAX_FRAME_BYTES, MAX_GRASP_MAP_VALUES,
    MotionRequest, MotionStatus, PlannerAction, SceneEstimate, TorqueCommand,
};

/// The shared-memory service type every process uses.
pub type Ipc = ipc::Service;

/// One publish-subscribe service: payload `P` (a type, or `[T]` for slices),
/// user header `H`, and its quality of service.
///
/// The port's type follows from the spec:
/// ```no_run
/// use duqim_shared::msg::JointState;
/// use duqim_shared::services::{self, Ipc, PANDA_STATE};
/// let node = services::node("example")?;
/// let state: iceoryx2::port::publisher::Publisher<Ipc, JointState, ()> =
///     services::publisher(&node, "", &PANDA_STATE)?;
/// # Ok::<(), duqim_shared::Error>(())
/// ```
/// and another payload type for the same service does not compile:
/// ```compile_fail
/// use duqim_shared::msg::TorqueCommand;
/// use duqim_shared::services::{self, Ipc, PANDA_STATE};
/// let node = services::node("example")?;
/// let state: iceoryx2::port::publisher::Publisher<Ipc, TorqueCommand, ()> =
///     services::publisher(&node, "", &PANDA_STATE)?;
/// # Ok::<(), duqim_shared::Error>(())
/// ```
pub struct ServiceSpec<P: ?Sized, H = ()> {
    /// Name and quality of service.
    pub info: ServiceInfo,
    types: PhantomData<fn(&P, &H)>,
}

// Manual impls: derives would require `P: Clone`, which `[T]` is not.
impl<P: ?Sized, H> Clone for ServiceSpec<P, H> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<P: ?Sized, H> Copy for ServiceSpec<P, H> {}

impl<P: ?Sized, H> Debug for ServiceSpec<P, H> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ServiceSpec")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

/// A service's description without its types, for listing every service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceInfo {
    /// Versioned name, e.g. `duqim/v1/panda/state`.
    pub name: &'static str,
    /// The payload's type name as iceoryx2 records it (`ZeroCopySend::type_name`),
    /// for tools and documentation; the conformance test checks it against the type.
    pub payload: &'static str,
    /// Samples a late subscriber receives on connecting.
    pub history: usize,
    /// Samples buffered per subscriber before the oldest is overwritten.
    pub subscriber_buffer: usize,
    /// Subscribers allowed.
    pub max_subscribers: usize,
    /// Publishers allowed.
    pub max_publishers: usize,
    /// Largest slice in elements, for slice payloads; 0 for fixed-size payloads.
    pub max_slice_len: usize,
}

impl<P: ?Sized, H> ServiceSpec<P, H> {
    /// The spec of a service with payload `P` and header `H`.
    pub const fn new(info: ServiceInfo) -> Self {
        Self {
            info,
            types: PhantomData,
        }
    }

    /// The untyped description.
    pub const fn info(&self) -> ServiceInfo {
        self.info
    }
}

const fn fixed<T>(
    name: &'static str,
    payload: &'static str,
    history: usize,
    buffer: usize,
) -> ServiceSpec<T> {
    ServiceSpec::new(ServiceInfo {
        name,
        payload,
        history,
        subscriber_buffer: buffer,
        max_subscribers: 8,
        max_publishers: 2,
        max_slice_len: 0,
    })
}

/// A slice service (a frame, a map): one publisher, the newest sample kept
/// for a late subscriber and two buffered, since a reader that falls behind
/// wants the latest image, not a queue of old ones.
const fn sliced<T, H>(
    name: &'static str,
    payload: &'static str,
    max_slice_len: usize,
) -> ServiceSpec<[T], H> {
    ServiceSpec::new(ServiceInfo {
        name,
        payload,
        history: 1,
        subscriber_buffer: 2,
        max_subscribers: 4,
        max_publishers: 1,
        max_slice_len,
    })
}

/// Perception → planner: the grasp network's quality, angle and width maps of each frame.
pub const GRASP_MAPS: ServiceSpec<[f32], GraspMapHeader> = sliced(
    "duqim/v1/perception/grasp_maps",
    "[f32] + duqim::v1::GraspMapHeader",
    MAX_GRASP_MAP_VALUES,
);

/// Joint and gripper state, every tick (1 kHz). Publisher: sim or robot link.
pub const PANDA_STATE: ServiceSpec<JointState> =
    fixed("duqim/v1/panda/state", "duqim::v1::JointState", 1, 4);
/// Torques, one per state. Publisher: controller; subscriber: sim or robot link.
pub const TORQUE_COMMAND: ServiceSpec<TorqueCommand> = fixed(
    "duqim/v1/panda/torque_command",
    "duqim::v1::TorqueCommand",
    0,
    4,
);
/// Franka Hand commands. Publisher: planner; subscriber: sim or robot link.
pub const GRIPPER_COMMAND: ServiceSpec<GripperCommand> = fixed(
    "duqim/v1/panda/gripper_command",
    "duqim::v1::GripperCommand",
    1,
    4,
);
/// RGB-D frames: [`CameraFrameHeader`] + `[u8]` slice. Publisher: sim or camera driver.
pub const CAMERA_FRAME: ServiceSpec<[u8], CameraFrameHeader> = sliced(
    "duqim/v1/camera/frame",
    "[u8] + duqim::v1::CameraFrameHeader",
    MAX_FRAME_BYTES,
);
/// "Take a picture now". Publisher: planner.
pub const CAMERA_REQUEST: ServiceSpec<CameraRequest> =
    fixed("duqim/v1/camera/request", "duqim::v1::CameraRequest", 0, 4);
/// Scene estimates. Publisher: perception; subscriber: planner.
pub const SCENE: ServiceSpec<SceneEstimate> = fixed(
    "duqim/v1/perception/scene",
    "duqim::v1::SceneEstimate",
    1,
    4,
);
/// Frames perception could not use, and why. Publisher: perception;
/// subscriber: planner (which then names the cause instead of timing out).
pub const FRAME_REFUSAL: ServiceSpec<FrameRefusal> = fixed(
    "duqim/v1/perception/refusal",
    "duqim::v1::FrameRefusal",
    1,
    4,
);
/// Simulator ground truth. Subscribers: the scorer and the oracle only.
pub const GROUND_TRUTH: ServiceSpec<GroundTruth> =
    fixed("duqim/v1/sim/ground_truth", "duqim::v1::GroundTruth", 1, 4);
/// Motion requests. Publisher: planner; subscriber: controller. While a motion
/// runs, the planner re-sends its request (same id) at ≥ 2 Hz as a heartbeat;
/// without it the controller's watchdog stops the motion after 1 s.
pub const MOTION_REQUEST: ServiceSpec<MotionRequest> = fixed(
    "duqim/v1/controller/motion_request",
    "duqim::v1::MotionRequest",
    0,
    8,
);
/// Motion outcomes. Publisher: controller; subscriber: planner.
pub const MOTION_STATUS: ServiceSpec<MotionStatus> = fixed(
    "duqim/v1/controller/motion_status",
    "duqim::v1::MotionStatus",
    1,
    16,
);
/// Controller health at 1 Hz. Publisher: controller.
pub const CONTROLLER_STATUS: ServiceSpec<ControllerStatus> = fixed(
    "duqim/v1/controller/status",
    "duqim::v1::ControllerStatus",
    1,
    4,
);

/// Each action the planner took and the belief it chose it on, for
/// recordings. Publisher: planner; subscriber: the recorder (no process
/// decides on it). A history of 16 lets a recorder that starts late still
/// see the episode's first actions.
pub const PLANNER_ACTION: ServiceSpec<PlannerAction> = fixed(
    "duqim/v1/planner/action",
    "duqim::v1::PlannerAction",
    16,
    16,
);

/// Lockstep with a planner-held clock: the ticks the simulator may run.
/// Publisher: planner; subscriber: sim.
pub const CLOCK_GRANT: ServiceSpec<ClockGrant> =
    fixed("duqim/v1/sim/clock_grant", "duqim::v1::ClockGrant", 1, 4);
/// Lockstep with a planner-held clock: where the simulator holds.
/// Publisher: sim; subscriber: planner.
pub const CLOCK_HELD: ServiceSpec<ClockHeld> =
    fixed("duqim/v1/sim/clock_held", "duqim::v1::ClockHeld", 1, 4);

/// Every service, for tools and tests.
pub const ALL: &[ServiceInfo] = &[
    PANDA_STATE.info(),
    TORQUE_COMMAND.info(),
    GRIPPER_COMMAND.info(),
    CAMERA_FRAME.info(),
    CAMERA_REQUEST.info(),
    SCENE.info(),
    FRAME_REFUSAL.info(),
    GRASP_MAPS.info(),
    GROUND_TRUTH.info(),
    MOTION_REQUEST.info(),
    MOTION_STATUS.info(),
    CONTROLLER_STATUS.info(),
    PLANNER_ACTION.info(),
    CLOCK_GRANT.info(),
    CLOCK_HELD.info(),
];

/// An event service: a wake-up without a payload, sent beside a
/// publish-subscribe service so that its reader can sleep instead of poll.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventSpec {
    /// Versioned name, e.g. `duqim/v1/panda/state/ready`.
    pub name: &'static str,
}

/// Lockstep: "a new joint state is out". Notifier: sim; listener: controller.
pub const STATE_READY: EventSpec = EventSpec {
    name: "duqim/v1/panda/state/ready",
};
/// Lockstep: "the torque answering the state is out". Notifier: the
/// controller's sim link; listener: sim.
pub const TORQUE_READY: EventSpec = EventSpec {
    name: "duqim/v1/panda/torque_command/ready",
};

/// Every event service, for tools and tests.
pub const EVENTS: &[EventSpec] = &[STATE_READY, TORQUE_READY];

fn open_event(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &EventSpec,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
    node.service_builder(&service_name(prefix, spec.name)?)
        .event()
        .open_or_create()
        .map_err(ipc(spec.name))
}

/// A notifier on the event service `spec`.
pub fn notifier(node: &Node<Ipc>, prefix: &str, spec: &EventSpec) -> Result<Notifier<Ipc>> {
    open_event(node, prefix, spec)?
        .notifier_builder()
        .create()
        .map_err(ipc(spec.name))
}

/// A listener on the event service `spec`.
pub fn listener(node: &Node<Ipc>, prefix: &str, spec: &EventSpec) -> Result<Listener<Ipc>> {
    open_event(node, prefix, spec)?
        .listener_builder()
        .create()
        .map_err(ipc(spec.name))
}

/// The one adapter from an iceoryx2 error to [`Error::Ipc`]: `what` names the
/// operation (`"send state"`, `"torque subscriber"`).
pub fn ipc<E: Debug>(what: &'static str) -> impl Fn(E) -> Error {
    move |e| Error::Ipc {
        service: what,
        detail: format!("{e:?}"),
    }
}

fn service_name(prefix: &str, name: &'static str) -> Result<ServiceName> {
    let full = format!("{prefix}{name}");
    ServiceName::new(&full).map_err(ipc(name))
}

/// Opens (or creates) a fixed-size service with `spec`'s QoS; keep the
/// factory where a process needs more than one port or asks about its peers.
pub fn open<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &ServiceSpec<T>,
) -> Result<PortFactory<Ipc, T, ()>> {
    node.service_builder(&service_name(prefix, spec.info.name)?)
        .publish_subscribe::<T>()
        .history_size(spec.info.history)
        .subscriber_max_buffer_size(spec.info.subscriber_buffer.max(spec.info.history))
        .max_subscribers(spec.info.max_subscribers)
        .max_publishers(spec.info.max_publishers)
        .open_or_create()
        .map_err(ipc(spec.info.name))
}

/// A publisher on the fixed-size service `spec`.
pub fn publisher<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &ServiceSpec<T>,
) -> Result<Publisher<Ipc, T, ()>> {
    open(node, prefix, spec)?
        .publisher_builder()
        .create()
        .map_err(ipc(spec.info.name))
}

/// A subscriber on the fixed-size service `spec`.
pub fn subscriber<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &ServiceSpec<T>,
) -> Result<Subscriber<Ipc, T, ()>> {
    open(node, prefix, spec)?
        .subscriber_builder()
        .create()
        .map_err(ipc(spec.info.name))
}

/// Opens (or creates) a slice service: `[T]` slices with an `H` user header.
pub fn open_slice<T, H>(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &ServiceSpec<[T], H>,
) -> Result<PortFactory<Ipc, [T], H>>
where
    T: Debug + ZeroCopySend + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    node.service_builder(&service_name(prefix, spec.info.name)?)
        .publish_subscribe::<[T]>()
        .user_header::<H>()
        .history_size(spec.info.history)
        .subscriber_max_buffer_size(spec.info.subscriber_buffer.max(spec.info.history))
        .max_subscribers(spec.info.max_subscribers)
        .max_publishers(spec.info.max_publishers)
        .open_or_create()
        .map_err(ipc(spec.info.name))
}

/// A slice publisher whose every slice is preallocated for the largest
/// payload of `spec`, so publishing never allocates.
pub fn slice_publisher<T, H>(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &ServiceSpec<[T], H>,
) -> Result<Publisher<Ipc, [T], H>>
where
    T: Debug + ZeroCopySend + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    open_slice(node, prefix, spec)?
        .publisher_builder()
        .initial_max_slice_len(spec.info.max_slice_len)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .map_err(ipc(spec.info.name))
}

/// A subscriber on the slice service `spec`.
pub fn slice_subscriber<T, H>(
    node: &Node<Ipc>,
    prefix: &str,
    spec: &ServiceSpec<[T], H>,
) -> Result<Subscriber<Ipc, [T], H>>
where
    T: Debug + ZeroCopySend + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    open_slice(node, prefix, spec)?
        .subscriber_builder()
        .create()
        .map_err(ipc(spec.info.name))
}

/// A node named `name` (e.g. `duqim-sim`), with iceoryx2's logging at
/// warnings (`IOX2_LOG_LEVEL` overrides) and its default configuration given
/// explicitly, so no process looks for, or warns about, a config file.
///
/// Under a supervisor that sets `DUQIM_PARENT_PID` to its own PID (the
/// launcher), the process also asks the kernel for SIGTERM when that parent
/// dies, by SIGKILL too, and stops at once if it already has: a killed
/// launcher takes its children down instead of orphaning them.
pub fn node(name: &str) -> Result<Node<Ipc>> {
    stop_with_parent();
    set_log_level_from_env_or(LogLevel::Warn);
    let node_name = NodeName::new(name).map_err(|e| Error::Ipc {
        service: "node",
        detail: format!("{name}: {e:?}"),
    })?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&Config::default())
        .create::<Ipc>()
        .map_err(ipc("node"))?;
    watch_stop_signals(&node);
    Ok(node)
}

/// The node of process `process` (e.g. `duqim-sim`) serving under `prefix`,
/// named `process@prefix` (see [`node`]), so that [`peers`] tells one
/// system's processes from another's on the same machine.
pub fn process_node(process: &str, prefix: &str) -> Result<Node<Ipc>> {
    node(&format!("{process}@{prefix}"))
}

/// How a peer process's node stands in iceoryx2's registry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// Its process runs.
    Alive,
    /// Its process died without cleaning up (killed, crashed).
    Dead,
    /// No node of that name: never started, or stopped cleanly.
    Absent,
}

/// The state of each of `processes` (as given to [`process_node`]) under
/// `prefix`, in order. Reads the node registry: call it when a wait drags on,
/// not in a loop that must be fast.
///
/// A dead node of one of `processes` (killed or crashed) is reported
/// [`Peer::Dead`] and its stale resources are removed on the way (its node
/// files, and its ports in every service; a service only it held goes too),
/// so that the process that notices a dead peer is also the one that cleans
/// up after it, and a killed process leaves nothing behind once a peer has
/// looked. Other dead nodes, and nodes of other prefixes, are left alone for
/// the peers that ask after them.
pub fn peers(prefix: &str, processes: &[&str]) -> Result<Vec<Peer>> {
    Ok(registry(prefix, processes, true)?
        .into_iter()
        .map(|(peer, _)| peer)
        .collect())
}

/// The PID of a live node of each of `processes` under `prefix`, in order
/// (`None`: no live node of that name). Reads the node registry as
/// [`peers`] does, but removes nothing: for a watcher that opens a pidfd on
/// each peer and learns of its end from the kernel.
pub fn alive_pids(prefix: &str, processes: &[&str]) -> Result<Vec<Option<u32>>> {
    Ok(registry(prefix, processes, false)?
        .into_iter()
        .map(|(peer, pid)| pid.filter(|_| peer == Peer::Alive))
        .collect())
}

/// One walk of the node registry: each of `processes`' state and, when
/// alive, its PID; with `clean`, the dead ones among them lose their stale
/// resources on the way (see [`peers`]).
fn registry(prefix: &str, processes: &[&str], clean: bool) -> Result<Vec<(Peer, Option<u32>)>> {
    let names: Vec<String> = processes.iter().map(|p| format!("{p}@{prefix}")).collect();
    let mut out = vec![(Peer::Absent, None); processes.len()];
    Node::<Ipc>::list(&Config::default(), |state| {
        let (name, seen, pid) = match &state {
            NodeState::Alive(v) => (
                v.details().as_ref().map(|d| d.name().to_string()),
                Peer::Alive,
                v.id()
                    .pid::<Ipc>()
                    .ok()
                    .and_then(|p| u32::try_from(p.value()).ok()),
            ),
            NodeState::Dead(v) => (
                v.details().as_ref().map(|d| d.name().to_string()),
                Peer::Dead,
                None,
            ),
            _ => return CallbackProgression::Continue,
        };
        let Some(name) = name else {
            return CallbackProgression::Continue;
        };
        for (slot, wanted) in out.iter_mut().zip(&names) {
            // A restarted process leaves a dead node beside its live one.
            if &name == wanted && slot.0 != Peer::Alive {
                *slot = (seen, pid);
            }
        }
        // Only the dead nodes asked about: a process that removed every dead
        // node of its prefix (the simulator asking after the planner) left
        // the next one to look (the planner asking after a killed controller)
        // an absent node, and it reported a kill as a clean stop.
        if clean
            && let NodeState::Dead(view) = state
            && names.contains(&name)
        {
            // It fails only while another process cleans the same node up.
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    })
    .map_err(|e| Error::Ipc {
        service: "node list",
        detail: format!("{e:?}"),
    })?;
    Ok(out)
}

/// The iceoryx2 files that name the system under `prefix`: its services'
/// static configs (`services/iox2_<hash>.service`, which name the service)
/// and its nodes' registry entries (`nodes/<id>/`, whose details name the
/// node `process@prefix`, and `nodes/iox2_<id>.*`). A service's shared
/// memory lives and goes with them; its segment names carry only hashes and
/// port ids, so they are not matched here. Empty once every process of the
/// prefix stopped cleanly, or died and a peer cleaned up (see [`peers`]).
/// Tests use it to check that a run left nothing behind without counting
/// another run's files on the same machine.
pub fn leftovers(prefix: &str) -> Vec<std::path::PathBuf> {
    use std::path::{Path, PathBuf};
    let root = Path::new("/tmp/iceoryx2");
    let entries = |dir: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(dir).map_or(Vec::new(), |d| {
            d.filter_map(|e| e.ok().map(|e| e.path())).collect()
        })
    };
    let file_name = |p: &Path| {
        p.file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    };
    let mut out = Vec::new();
    // Services: `iox2_<hash>.service` names the service.
    for f in entries(&root.join("services")) {
        let text = std::fs::read_to_string(&f).unwrap_or_default();
        if text.lines().any(|l| {
            l.strip_prefix("service_name = \"")
                .is_some_and(|n| n.starts_with(prefix))
        }) {
            out.push(f);
        }
    }
    // Nodes: `nodes/<id>/iox2_node.details` names the node (`process@prefix`);
    // beside the folder, `nodes/iox2_<id>.*`.
    let ours = format!("@{prefix}");
    for dir in entries(&root.join("nodes"))
        .into_iter()
        .filter(|d| d.is_dir())
    {
        let details = std::fs::read_to_string(dir.join("iox2_node.details")).unwrap_or_default();
        if !details.lines().any(|l| {
            l.starts_with("name = ") && l.trim_end().trim_end_matches('"').ends_with(&ours)
        }) {
            continue;
        }
        let id = file_name(&dir);
        out.extend(entries(&dir));
        for f in entries(&root.join("nodes")) {
            if file_name(&f).starts_with(&format!("iox2_{id}.")) {
                out.push(f);
            }
        }
        out.push(dir);
    }
    out.sort();
    out.dedup();
    out
}

/// See [`node`]: SIGTERM when the supervisor named by `DUQIM_PARENT_PID` dies.
fn stop_with_parent() {
    let Some(parent) = std::env::var("DUQIM_PARENT_PID")
        .ok()
        .and_then(|p| p.trim().parse::<libc::pid_t>().ok())
    else {
        return;
    };
    // SAFETY: prctl(2), getppid(2) and raise(3) with constant arguments.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
        // The parent may have died before the request: then stop now.
        if libc::getppid() != parent {
            libc::raise(libc::SIGTERM);
        }
    }
}

/// Set for good by SIGINT or SIGTERM (see [`watch_stop_signals`]).
static STOP: std::sync::LazyLock<std::sync::Arc<std::sync::atomic::AtomicBool>> =
    std::sync::LazyLock::new(Default::default);

/// Makes SIGINT and SIGTERM sticky for this process.
///
/// iceoryx2 keeps only the last signal it caught, in one slot that reading
/// clears: a SIGTERM followed by another handled signal before the process
/// looks (SIGTERM and SIGCONT pending together are delivered lowest number
/// first, so a stopped process sent both sees SIGCONT last) was lost, and
/// the process ran on. A flag of our own, set by a handler chained after
/// iceoryx2's, is never overwritten. iceoryx2's handler is installed first
/// (by a zero wait, which also takes a stop that came during start-up).
fn watch_stop_signals(node: &Node<Ipc>) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if let Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) =
            node.wait(core::time::Duration::ZERO)
        {
            STOP.store(true, std::sync::atomic::Ordering::SeqCst);
        }
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Fails only for a forbidden signal number; these are allowed.
            let _ = signal_hook::flag::register(sig, std::sync::Arc::clone(&STOP));
        }
    });
}

/// Sleeps `cycle` on `node`; false once SIGINT or SIGTERM has arrived, and on
/// every call after that.
///
/// iceoryx2 reports any signal that cuts the sleep short as `Interrupt`,
/// SIGCONT after a SIGSTOP included, and only a process that was told to stop
/// may stop: the sticky flag of [`watch_stop_signals`] says whether it was.
/// Every node of this project comes from [`node`], which installed that
/// flag's handlers.
pub fn keep_running(node: &Node<Ipc>, cycle: core::time::Duration) -> bool {
    use std::sync::atomic::Ordering;
    if STOP.load(Ordering::SeqCst) {
        return false;
    }
    if let Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) = node.wait(cycle) {
        STOP.store(true, Ordering::SeqCst);
    }
    !STOP.load(Ordering::SeqCst)
}

#[cfg(test)]
mod tests {
    //! Conformance: every service opens with its spec, carries its payload
    //! across a publisher/subscriber pair unchanged, and refuses the wrong type.

    use super::*;
    use crate::msg::*;
    use crate::panda::READY;

    fn prefix(test: &str) -> String {
        format!("test-{}-{test}/", std::process::id())
    }

    fn round_trip<T: Debug + ZeroCopySend + Copy + PartialEq + 'static>(
        node: &Node<Ipc>,
        prefix: &str,
        spec: &ServiceSpec<T>,
        value: T,
    ) {
        // The documented payload name is the type's own.
        // SAFETY: `type_name` is a plain accessor generated by the derive.
        assert_eq!(
            unsafe { <T as ZeroCopySend>::type_name() },
            spec.info.payload
        );
        let subscriber = subscriber(node, prefix, spec).unwrap();
        let publisher = publisher(node, prefix, spec).unwrap();
        let sample = publisher.loan_uninit().unwrap().write_payload(value);
        sample.send().unwrap();
        let got = subscriber.receive().unwrap().expect("a sample");
        assert_eq!(*got.payload(), value, "{}", spec.info.name);
    }

    #[test]
    fn names_are_versioned_unique_and_payloads_named() {
        let mut names: Vec<_> = ALL.iter().map(|s| s.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ALL.len());
        for s in ALL {
            assert!(s.name.starts_with("duqim/v1/"), "{}", s.name);
            assert!(s.payload.contains("duqim::v1::"), "{}", s.payload);
        }
    }

    #[test]
    fn every_fixed_size_service_carries_its_payload() {
        let node = node("duqim-shared-conformance").unwrap();
        let p = prefix("fixed");
        round_trip(&node, &p, &PANDA_STATE, {
            let mut s = JointState::at_rest(READY);
            s.seq = 42;
            s
        });
        round_trip(
            &node,
            &p,
            &TORQUE_COMMAND,
            TorqueCommand {
                seq: 1,
                state_seq: 42,
                stamp_ns: 7,
                tau: [1.0, -2.0, 3.0, -4.0, 0.5, 0.25, -0.125],
            },
        );
        round_trip(
            &node,
            &p,
            &GRIPPER_COMMAND,
            GripperCommand::new(3, GripperAction::Grasp, 0.03, 0.05, 20.0),
        );
        round_trip(&node, &p, &CAMERA_REQUEST, CameraRequest { seq: 9 });
        round_trip(&node, &p, &CLOCK_GRANT, ClockGrant { until_seq: 20 });
        round_trip(&node, &p, &CLOCK_HELD, ClockHeld { next_seq: 20 });
        let mut scene = SceneEstimate::empty();
        scene.n_objects = 2;
        scene.adjacency[0][1] = 0.75;
        round_trip(&node, &p, &SCENE, scene);
        round_trip(
            &node,
            &p,
            &FRAME_REFUSAL,
            FrameRefusal::new(3, 7, "image 640×480; the model takes 320×240"),
        );
        let mut gt = GroundTruth::empty();
        gt.support[3][1] = 1;
        round_trip(&node, &p, &GROUND_TRUTH, gt);
        round_trip(
            &node,
            &p,
            &MOTION_REQUEST,
            MotionRequest {
                id: 5,
                kind: MotionKind::JointTarget.code(),
                _pad: 0,
                q_target: READY,
                velocity_scale: 0.5,
                acceleration_scale: 0.5,
            },
        );
        round_trip(
            &node,
            &p,
            &MOTION_STATUS,
            MotionStatus {
                request_id: 5,
                state: MotionState::Finished.code(),
                error: MotionError::None.code(),
                stamp_ns: 1,
                remaining_s: 0.0,
                q: READY,
            },
        );
        let mut action = PlannerAction::new(
            2,
            ActionKind::Grasp,
            &crate::adjacency::Adjacency::from_fn(2, |i, _| if i == 0 { 0.8 } else { 0.1 })
                .unwrap(),
        );
        action.object = 1;
        round_trip(&node, &p, &PLANNER_ACTION, action);
        round_trip(
            &node,
            &p,
            &CONTROLLER_STATUS,
            ControllerStatus {
                ticks: 1000,
                ..Default::default()
            },
        );
    }

    #[test]
    fn a_peer_with_other_settings_is_refused() {
        // Types are checked by the compiler (`publisher(&node, p, &PANDA_STATE)`
        // is a `Publisher<Ipc, JointState, ()>`); a process built with another
        // payload or QoS under the same name is refused by iceoryx2 at run time.
        let node = node("duqim-shared-wrong-type").unwrap();
        let p = prefix("wrong");
        let _state = open(&node, &p, &PANDA_STATE).unwrap();
        let other: ServiceSpec<TorqueCommand> =
            fixed(PANDA_STATE.info.name, "duqim::v1::TorqueCommand", 1, 4);
        let err = open(&node, &p, &other).unwrap_err();
        assert!(err.to_string().contains(PANDA_STATE.info.name), "{err}");
    }

    #[test]
    fn full_grasp_maps_cross_zero_copy() {
        let node = node("duqim-shared-grasp-maps").unwrap();
        let p = prefix("grasp");
        let subscriber = slice_subscriber(&node, &p, &GRASP_MAPS).unwrap();
        let publisher = slice_publisher(&node, &p, &GRASP_MAPS).unwrap();
        let (w, h) = (MAX_IMAGE_WIDTH, MAX_IMAGE_HEIGHT);
        let header = GraspMapHeader {
            seq: 4,
            width: w,
            height: h,
            planes: crate::grasp::MAP_PLANES as u32,
            camera_pose: Pose::IDENTITY,
            intrinsics: Intrinsics::d435_like(w, h),
            ..Default::default()
        };
        let mut sample = publisher.loan_slice_uninit(header.values()).unwrap();
        *sample.user_header_mut() = header;
        let sample = sample.write_from_fn(|i| (i % 1000) as f32 * 1e-3);
        sample.send().unwrap();
        let got = subscriber.receive().unwrap().expect("maps");
        got.user_header().validate(got.payload().len()).unwrap();
        assert_eq!(*got.user_header(), header);
        let quality = header.plane(got.payload(), GraspPlane::Quality);
        assert_eq!(quality.len(), (w * h) as usize);
        assert!(
            got.payload()
                .iter()
                .enumerate()
                .all(|(i, &x)| x == (i % 1000) as f32 * 1e-3)
        );
    }

    #[test]
    fn a_full_camera_frame_crosses_zero_copy() {
        let node = node("duqim-shared-camera").unwrap();
        let p = prefix("camera");
        let subscriber = slice_subscriber(&node, &p, &CAMERA_FRAME).unwrap();
        let publisher = slice_publisher(&node, &p, &CAMERA_FRAME).unwrap();
        let (w, h) = (MAX_IMAGE_WIDTH, MAX_IMAGE_HEIGHT);
        let layout = FrameLayout::rgbd(w as usize, h as usize);
        let mut sample = publisher.loan_slice_uninit(layout.len()).unwrap();
        *sample.user_header_mut() = CameraFrameHeader {
            seq: 1,
            stamp_ns: 2,
            joint_state_seq: 3,
            ..CameraFrameHeader::rgbd(w, h, Intrinsics::d435_like(w, h), Pose::IDENTITY)
        };
        let sample = sample.write_from_fn(|i| (i % 251) as u8);
        sample.send().unwrap();
        let got = subscriber.receive().unwrap().expect("a frame");
        let layout_back = got.user_header().validate(got.payload().len()).unwrap();
        assert_eq!(layout_back, layout);
        assert!(
            got.payload()
                .iter()
                .enumerate()
                .all(|(i, &b)| b == (i % 251) as u8)
        );
    }
}
