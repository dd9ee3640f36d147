//! What the recorder listens to: one subscriber per published service, each
//! sample validated and copied out at once (so no sample is held while the
//! recording is written), and counts of what was received, refused as
//! invalid, or lost.
//!
//! The recorder is one more subscriber. iceoryx2's publishers overwrite a
//! slow subscriber's oldest sample instead of waiting for it, so however far
//! the recorder falls behind, no other process waits on it; what it missed
//! shows as gaps in the messages' sequence numbers, counted here.

use duqim_shared::msg::{
    CameraFrameHeader, GraspMapHeader, GripperCommand, GroundTruth, JointState, MotionRequest,
    MotionStatus, PlannerAction, SceneEstimate,
};
use duqim_shared::services::{self, Ipc};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::error::Result;

/// One message copied out of shared memory.
#[derive(Debug, Clone)]
pub enum Message {
    /// An RGB-D frame and its bytes.
    Frame(CameraFrameHeader, Vec<u8>),
    /// Perception's estimate of a frame.
    Scene(Box<SceneEstimate>),
    /// The grasp network's maps of a frame.
    Maps(GraspMapHeader, Vec<f32>),
    /// The arm's state (one in `state_period_ns` of robot time is kept).
    State(JointState),
    /// A motion the planner asked for (heartbeat repeats are left out).
    Request(MotionRequest),
    /// The controller's report on a motion (repeats are left out).
    Status(MotionStatus),
    /// A Franka Hand command.
    Gripper(GripperCommand),
    /// The simulator's ground truth.
    Truth(Box<GroundTruth>),
    /// An action the planner took and its belief.
    Action(Box<PlannerAction>),
}

impl Message {
    /// Frames and maps are megabytes each; the queue bounds them apart.
    pub fn is_heavy(&self) -> bool {
        matches!(self, Self::Frame(..) | Self::Maps(..))
    }

    /// The service it came from, for counts and messages.
    pub fn kind(&self) -> Kind {
        match self {
            Self::Frame(..) => Kind::Frame,
            Self::Scene(_) => Kind::Scene,
            Self::Maps(..) => Kind::Maps,
            Self::State(_) => Kind::State,
            Self::Request(_) => Kind::Request,
            Self::Status(_) => Kind::Status,
            Self::Gripper(_) => Kind::Gripper,
            Self::Truth(_) => Kind::Truth,
            Self::Action(_) => Kind::Action,
        }
    }
}

/// The services recorded, as indices into [`Counts`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `duqim/v1/camera/frame`.
    Frame,
    /// `duqim/v1/perception/scene`.
    Scene,
    /// `duqim/v1/perception/grasp_maps`.
    Maps,
    /// `duqim/v1/panda/state`.
    State,
    /// `duqim/v1/controller/motion_request`.
    Request,
    /// `duqim/v1/controller/motion_status`.
    Status,
    /// `duqim/v1/panda/gripper_command`.
    Gripper,
    /// `duqim/v1/sim/ground_truth`.
    Truth,
    /// `duqim/v1/planner/action`.
    Action,
}

impl Kind {
    /// Every kind, in [`Counts`] order.
    pub const ALL: [Kind; 9] = [
        Kind::Frame,
        Kind::Scene,
        Kind::Maps,
        Kind::State,
        Kind::Request,
        Kind::Status,
        Kind::Gripper,
        Kind::Truth,
        Kind::Action,
    ];

    /// A short name for summaries.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Frame => "frames",
            Kind::Scene => "scene estimates",
            Kind::Maps => "grasp maps",
            Kind::State => "joint states",
            Kind::Request => "motion requests",
            Kind::Status => "motion status",
            Kind::Gripper => "gripper commands",
            Kind::Truth => "ground truth",
            Kind::Action => "planner actions",
        }
    }
}

/// Per service: messages taken, refused as invalid, and lost (sequence gaps
/// where a sequence number allows counting them, or a full queue).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Received and passed on.
    pub taken: [u64; 9],
    /// Received but invalid (NaN, bad codes, sizes): not recorded.
    pub refused: [u64; 9],
    /// Overwritten before the recorder read them, or dropped at a full queue.
    pub lost: [u64; 9],
}

impl Counts {
    /// `self[kind]` of one of the three tables.
    pub fn get(table: &[u64; 9], kind: Kind) -> u64 {
        table[kind as usize]
    }
}

/// Counts messages a monotonically numbered stream skipped.
#[derive(Debug, Default, Clone, Copy)]
struct Gaps {
    last: Option<u64>,
}

impl Gaps {
    /// Messages skipped between the last sequence number and `seq`; a
    /// number that goes back (a restarted publisher) starts afresh.
    fn skipped(&mut self, seq: u64) -> u64 {
        let n = match self.last {
            Some(last) if seq > last => seq - last - 1,
            _ => 0,
        };
        self.last = Some(seq);
        n
    }
}

/// What the recorder has seen of every service: counts and sequence gaps.
struct Tally {
    gaps: [Gaps; 9],
    counts: Counts,
    handed: usize,
}

impl Tally {
    fn refuse(&mut self, kind: Kind, e: &duqim_shared::Error) {
        let n = &mut self.counts.refused[kind as usize];
        if *n == 0 {
            // Once per service: a corrupt sender must not flood the log.
            tracing::warn!(
                "refused an invalid {} message (not recorded): {e}",
                kind.name()
            );
        }
        *n += 1;
    }

    /// Counts `m` taken (and the gap before `seq`, for numbered streams)
    /// and hands it to `out`.
    fn take(&mut self, seq: Option<u64>, m: Message, out: &mut dyn FnMut(Message)) {
        let k = m.kind() as usize;
        if let Some(seq) = seq {
            self.counts.lost[k] += self.gaps[k].skipped(seq);
        }
        self.counts.taken[k] += 1;
        self.handed += 1;
        out(m);
    }
}

/// What a check makes of one received sample.
// One lives on the stack for one sample and moves straight into the queue:
// boxing the message (a joint state, a request) would only add an allocation.
#[allow(clippy::large_enum_variant)]
enum Verdict {
    /// Record it (counting the gap before the sequence number, if one).
    Take(Option<u64>, Message),
    /// Not recorded, on purpose (a decimated state, a heartbeat repeat).
    Skip,
    /// Invalid: counted and logged once, not recorded.
    Refuse(duqim_shared::Error),
}

/// Takes every sample waiting on `sub`, oldest first, and does with each
/// what `check` says.
fn drain_one<T>(
    sub: &Subscriber<Ipc, T, ()>,
    what: &'static str,
    kind: Kind,
    tally: &mut Tally,
    out: &mut dyn FnMut(Message),
    mut check: impl FnMut(T) -> Verdict,
) -> Result<()>
where
    T: core::fmt::Debug + Copy + ZeroCopySend,
{
    while let Some(s) = sub.receive().map_err(services::ipc(what))? {
        match check(*s.payload()) {
            Verdict::Take(seq, m) => tally.take(seq, m, out),
            Verdict::Skip => {}
            Verdict::Refuse(e) => tally.refuse(kind, &e),
        }
    }
    Ok(())
}

/// Every subscription, and what it has seen.
pub struct Inbox {
    frames: Subscriber<Ipc, [u8], CameraFrameHeader>,
    scenes: Subscriber<Ipc, SceneEstimate, ()>,
    maps: Subscriber<Ipc, [f32], GraspMapHeader>,
    states: Subscriber<Ipc, JointState, ()>,
    requests: Subscriber<Ipc, MotionRequest, ()>,
    status: Subscriber<Ipc, MotionStatus, ()>,
    gripper: Subscriber<Ipc, GripperCommand, ()>,
    truth: Subscriber<Ipc, GroundTruth, ()>,
    actions: Subscriber<Ipc, PlannerAction, ()>,
    /// Robot time between two joint states kept (ns).
    state_period_ns: u64,
    next_state_ns: u64,
    last_request: Option<MotionRequest>,
    last_status: Option<(u64, u32, u32)>,
    tally: Tally,
}

impl Inbox {
    /// Subscribes to every recorded service under `prefix`.
    pub fn open(node: &Node<Ipc>, prefix: &str, state_period_ns: u64) -> Result<Self> {
        Ok(Self {
            frames: services::slice_subscriber(node, prefix, &services::CAMERA_FRAME)?,
            scenes: services::subscriber(node, prefix, &services::SCENE)?,
            maps: services::slice_subscriber(node, prefix, &services::GRASP_MAPS)?,
            states: services::subscriber(node, prefix, &services::PANDA_STATE)?,
            requests: services::subscriber(node, prefix, &services::MOTION_REQUEST)?,
            status: services::subscriber(node, prefix, &services::MOTION_STATUS)?,
            gripper: services::subscriber(node, prefix, &services::GRIPPER_COMMAND)?,
            truth: services::subscriber(node, prefix, &services::GROUND_TRUTH)?,
            actions: services::subscriber(node, prefix, &services::PLANNER_ACTION)?,
            state_period_ns,
            next_state_ns: 0,
            last_request: None,
            last_status: None,
            tally: Tally {
                gaps: [Gaps::default(); 9],
                counts: Counts::default(),
                handed: 0,
            },
        })
    }

    /// What was taken, refused and lost so far.
    pub fn counts(&self) -> Counts {
        self.tally.counts
    }

    /// Takes every sample waiting, oldest first, and hands each valid one
    /// to `out`; returns how many were handed on.
    pub fn drain(&mut self, out: &mut dyn FnMut(Message)) -> Result<usize> {
        let ipc = services::ipc;
        let before = self.tally.handed;
        let tally = &mut self.tally;
        // In the order the services were listed; frames and maps are slices
        // with a header, the rest one value each.
        while let Some(s) = self.frames.receive().map_err(ipc("frame receive"))? {
            let h = *s.user_header();
            match h.validate(s.payload().len()) {
                Ok(_) => tally.take(Some(h.seq), Message::Frame(h, s.payload().to_vec()), out),
                Err(e) => tally.refuse(Kind::Frame, &e),
            }
        }
        drain_one(
            &self.scenes,
            "scene receive",
            Kind::Scene,
            tally,
            out,
            |scene| match scene.validate() {
                Ok(()) => Verdict::Take(Some(scene.seq), Message::Scene(Box::new(scene))),
                Err(e) => Verdict::Refuse(e),
            },
        )?;
        while let Some(s) = self.maps.receive().map_err(ipc("grasp map receive"))? {
            let h = *s.user_header();
            let values = s.payload();
            let valid = h
                .validate(values.len())
                .and_then(|()| duqim_shared::validate::all_finite_f32("grasp maps", values));
            match valid {
                Ok(()) => tally.take(Some(h.seq), Message::Maps(h, values.to_vec()), out),
                Err(e) => tally.refuse(Kind::Maps, &e),
            }
        }
        let (period, next) = (self.state_period_ns, &mut self.next_state_ns);
        drain_one(
            &self.states,
            "state receive",
            Kind::State,
            tally,
            out,
            |state| {
                if let Err(e) = state.validate() {
                    return Verdict::Refuse(e);
                }
                // Decimated on purpose (a 1 kHz arm drawn at 50 Hz looks the
                // same); not counted as lost.
                let due = state.stamp_ns >= *next;
                // A clock that went back (a new episode on the same prefix).
                let went_back = state.stamp_ns.saturating_add(2 * period) < *next;
                if !(due || went_back) {
                    return Verdict::Skip;
                }
                *next = state.stamp_ns + period;
                Verdict::Take(None, Message::State(state))
            },
        )?;
        let last_request = &mut self.last_request;
        drain_one(
            &self.requests,
            "motion request receive",
            Kind::Request,
            tally,
            out,
            |r| {
                if let Err(e) = r.validate() {
                    return Verdict::Refuse(e);
                }
                // The planner re-sends a running motion's request as a heartbeat.
                if last_request.is_some_and(|last| last.id == r.id) {
                    return Verdict::Skip;
                }
                *last_request = Some(r);
                Verdict::Take(None, Message::Request(r))
            },
        )?;
        let last_status = &mut self.last_status;
        drain_one(
            &self.status,
            "motion status receive",
            Kind::Status,
            tally,
            out,
            |st| {
                let key = (st.request_id, st.state, st.error);
                if *last_status == Some(key) {
                    return Verdict::Skip;
                }
                *last_status = Some(key);
                match duqim_shared::msg::MotionState::try_from(st.state)
                    .and_then(|_| duqim_shared::msg::MotionError::try_from(st.error))
                    .and_then(|_| duqim_shared::validate::all_finite("motion status q", &st.q))
                {
                    Ok(_) => Verdict::Take(None, Message::Status(st)),
                    Err(e) => Verdict::Refuse(e),
                }
            },
        )?;
        drain_one(
            &self.gripper,
            "gripper command receive",
            Kind::Gripper,
            tally,
            out,
            |g| match g.validate() {
                Ok(_) => Verdict::Take(Some(g.seq), Message::Gripper(g)),
                Err(e) => Verdict::Refuse(e),
            },
        )?;
        drain_one(
            &self.truth,
            "ground truth receive",
            Kind::Truth,
            tally,
            out,
            |t| match t.validate() {
                Ok(()) => Verdict::Take(None, Message::Truth(Box::new(t))),
                Err(e) => Verdict::Refuse(e),
            },
        )?;
        drain_one(
            &self.actions,
            "planner action receive",
            Kind::Action,
            tally,
            out,
            |a| match a.validate() {
                Ok(()) => Verdict::Take(Some(a.seq), Message::Action(Box::new(a))),
                Err(e) => Verdict::Refuse(e),
            },
        )?;
        Ok(self.tally.handed - before)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_count_skipped_numbers_and_survive_a_restart() {
        let mut g = Gaps::default();
        assert_eq!(g.skipped(5), 0);
        assert_eq!(g.skipped(6), 0);
        assert_eq!(g.skipped(9), 2);
        // A publisher that starts again from 0 is not a loss.
        assert_eq!(g.skipped(0), 0);
        assert_eq!(g.skipped(1), 0);
    }

    #[test]
    fn kinds_index_the_count_tables() {
        for (i, k) in Kind::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i, "{}", k.name());
        }
    }
}
