//! The full-rate state stream: one iceoryx2 service per arm,
//! `vinebank/<bank>/arm/<id>/state`, carrying [`ArmStateFrame`] by value.
//!
//! Latest-value semantics: safe overflow (the publisher, on the control
//! thread, never waits), history 1 (a late reader gets the newest frame at
//! once), a reader buffer of [`FRAME_READER_BUFFER`](crate::tuning::FRAME_READER_BUFFER) frames. A slow reader
//! misses frames but never sees one twice or out of order. Each frame also
//! notifies the event service of the same name, so a reader can block.

use crate::transport::{err, node_name, service_name};
use crate::tuning::{FRAME_MAX_NODES, FRAME_MAX_READERS, FRAME_READER_BUFFER};
use crate::{BusSettings, Iceoryx2Error};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::Duration;
use vinebank_msg::{ArmId, STATE_FRAME_VERSION, StateFrame, phase_number};
use vinebank_transport::{StateFrameSink, TransportError};

/// One arm's state in one control period, as it lies in shared memory.
/// A public interface (docs/reference/state-frame.md): 128 bytes,
/// align 8, little-endian on every host vinebank runs on.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vinebank::ArmStateFrame")]
pub struct ArmStateFrame {
    /// Layout version (= 1).
    pub version: u32,
    /// The arm's id.
    pub arm: u32,
    /// Per arm, +1 per frame.
    pub seq: u64,
    /// Agent clock, s since the Unix epoch.
    pub time_s: f64,
    /// 0 idle, 1 aim, 2 extend, 3 grasp, 4 detach, 5 release, 6 retract, 7 halted.
    pub phase: u32,
    /// Fault bits (`vinebank_msg::fault_bits`).
    pub faults: u32,
    /// The apple being picked, -1 when none.
    pub target_apple: i64,
    /// Measured tip length, m.
    pub length_m: f64,
    /// Measured tip pitch, degrees.
    pub pitch_deg: f64,
    /// Measured tip rotation, degrees.
    pub rotation_deg: f64,
    /// Set point length, m.
    pub set_length_m: f64,
    /// Set point pitch, degrees.
    pub set_pitch_deg: f64,
    /// Set point rotation, degrees.
    pub set_rotation_deg: f64,
    /// Steering motors 1-3, degrees.
    pub motor_deg: [f64; 3],
    /// The central pulley, degrees.
    pub length_motor_deg: f64,
    /// Measured pressure, Pa.
    pub pressure_pa: f64,
}

impl From<&StateFrame> for ArmStateFrame {
    fn from(f: &StateFrame) -> Self {
        Self {
            version: STATE_FRAME_VERSION,
            arm: u32::from(f.arm.0),
            seq: f.seq,
            time_s: f.time_s,
            phase: phase_number(f.phase),
            faults: f.faults,
            target_apple: f.target_apple.map_or(-1, |a| i64::from(a.0)),
            length_m: f.measured[0],
            pitch_deg: f.measured[1],
            rotation_deg: f.measured[2],
            set_length_m: f.set_point[0],
            set_pitch_deg: f.set_point[1],
            set_rotation_deg: f.set_point[2],
            motor_deg: f.motor_deg,
            length_motor_deg: f.length_motor_deg,
            pressure_pa: f.pressure_pa,
        }
    }
}

/// The service name of `arm`'s frames.
#[must_use]
pub fn frame_service_name(bank: &str, arm: ArmId) -> String {
    format!("vinebank/{bank}/arm/{}/state", arm.0)
}

/// A node of the bank's frame services, named `vinebank/<bank>/<what>`.
fn frame_node<S: Service>(settings: &BusSettings, what: &str) -> Result<Node<S>, Iceoryx2Error> {
    NodeBuilder::new()
        .name(&node_name(&format!("vinebank/{}/{what}", settings.bank))?)
        .config(&settings.iceoryx2_config()?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(Iceoryx2Error::open("frame node"))
}

type FrameFactory<S> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, ArmStateFrame, ()>;

fn open_frames<S: Service>(
    node: &Node<S>,
    bank: &str,
    arm: ArmId,
) -> Result<(FrameFactory<S>, iceoryx2::service::port_factory::event::PortFactory<S>), Iceoryx2Error> {
    let name = service_name(&frame_service_name(bank, arm))?;
    let data = node
        .service_builder(&name)
        .publish_subscribe::<ArmStateFrame>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(FRAME_READER_BUFFER)
        .max_publishers(1)
        .max_subscribers(FRAME_MAX_READERS)
        .max_nodes(FRAME_MAX_NODES)
        .open_or_create()
        .map_err(Iceoryx2Error::open(name.as_str()))?;
    let event = node
        .service_builder(&name)
        .event()
        .max_notifiers(16)
        .max_listeners(FRAME_MAX_READERS)
        .max_nodes(36)
        .open_or_create()
        .map_err(Iceoryx2Error::open(format!("{} (event)", name.as_str())))?;
    Ok((data, event))
}

/// Publishes one arm's frames: owned by its control thread.
pub struct FramePublisher<S: Service> {
    publisher: Publisher<S, ArmStateFrame, ()>,
    notifier: Notifier<S>,
    _node: Node<S>,
}

impl<S: Service> FramePublisher<S> {
    /// Opens `arm`'s frame service on the bank's bus.
    ///
    /// # Errors
    /// [`Iceoryx2Error`] if the service cannot be opened or already has a publisher.
    pub fn open(settings: &BusSettings, arm: ArmId) -> Result<Self, Iceoryx2Error> {
        let node = frame_node(settings, &format!("frames/arm/{}", arm.0))?;
        let (data, event) = open_frames(&node, &settings.bank, arm)?;
        let publisher = match data.publisher_builder().create() {
            Ok(p) => p,
            Err(_) => {
                // The arm's last agent may have been SIGKILLed with nobody
                // cleaning up yet: remove what the dead left, then try again.
                crate::transport::remove_dead_nodes::<S>(node.config());
                data.publisher_builder()
                    .create()
                    .map_err(Iceoryx2Error::open(format!("frame publisher (another agent of arm {}?)", arm.0)))?
            }
        };
        let notifier = event.notifier_builder().create().map_err(Iceoryx2Error::open("frame notifier"))?;
        Ok(Self { publisher, notifier, _node: node })
    }

    /// Publishes one frame: written in place into shared memory, no
    /// serialisation, no allocation; never waits for a reader.
    ///
    /// # Errors
    /// [`TransportError`] if iceoryx2 refused the loan or the send.
    pub fn publish(&mut self, frame: &ArmStateFrame) -> Result<(), TransportError> {
        let sample = self.publisher.loan_uninit().map_err(|e| err("frame loan", e))?;
        sample.write_payload(*frame).send().map_err(|e| err("frame send", e))?;
        let _ = self.notifier.notify();
        Ok(())
    }
}

impl<S: Service> StateFrameSink for FramePublisher<S>
where
    Self: Send,
{
    fn send(&mut self, frame: &StateFrame) -> Result<(), TransportError> {
        self.publish(&ArmStateFrame::from(frame))
    }
}

/// Reads one arm's frames.
pub struct FrameSubscriber<S: Service> {
    subscriber: Subscriber<S, ArmStateFrame, ()>,
    listener: Listener<S>,
    _node: Node<S>,
}

impl<S: Service> FrameSubscriber<S> {
    /// Opens `arm`'s frame service (creating it if no agent has yet).
    ///
    /// # Errors
    /// [`Iceoryx2Error`] if the service cannot be opened.
    pub fn open(settings: &BusSettings, arm: ArmId) -> Result<Self, Iceoryx2Error> {
        let node = frame_node(settings, "frames/reader")?;
        let (data, event) = open_frames(&node, &settings.bank, arm)?;
        let subscriber = data.subscriber_builder().create().map_err(Iceoryx2Error::open("frame subscriber"))?;
        let listener = event.listener_builder().create().map_err(Iceoryx2Error::open("frame listener"))?;
        Ok(Self { subscriber, listener, _node: node })
    }

    /// The next frame waiting, oldest first.
    ///
    /// # Errors
    /// [`TransportError`] if iceoryx2 fails the receive.
    pub fn take_next(&mut self) -> Result<Option<ArmStateFrame>, TransportError> {
        Ok(self.subscriber.receive().map_err(|e| err("frame receive", e))?.map(|s| *s.payload()))
    }

    /// Blocks until a frame is published or `timeout` passed.
    ///
    /// # Errors
    /// [`TransportError`] if the wait fails.
    pub fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(err("frame wait", e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::tests::isolated;
    use vinebank_msg::{AppleId, ArmPhase};

    fn frame(seq: u64) -> StateFrame {
        StateFrame {
            arm: ArmId(3),
            seq,
            time_s: 1.5e9,
            phase: ArmPhase::Extend,
            faults: vinebank_msg::fault_bits::TIP_STALE,
            target_apple: Some(AppleId(42)),
            measured: [0.8, 20.0, 90.0],
            set_point: [0.9, 21.0, 91.0],
            motor_deg: [1.0, 2.0, 3.0],
            length_motor_deg: 2291.8,
            pressure_pa: 55_000.0,
        }
    }

    #[test]
    fn the_frame_layout_is_the_published_one() {
        use std::mem::{align_of, offset_of, size_of};
        assert_eq!(size_of::<ArmStateFrame>(), 128);
        assert_eq!(align_of::<ArmStateFrame>(), 8);
        let offsets = [
            offset_of!(ArmStateFrame, version),
            offset_of!(ArmStateFrame, arm),
            offset_of!(ArmStateFrame, seq),
            offset_of!(ArmStateFrame, time_s),
            offset_of!(ArmStateFrame, phase),
            offset_of!(ArmStateFrame, faults),
            offset_of!(ArmStateFrame, target_apple),
            offset_of!(ArmStateFrame, length_m),
            offset_of!(ArmStateFrame, set_length_m),
            offset_of!(ArmStateFrame, motor_deg),
            offset_of!(ArmStateFrame, length_motor_deg),
            offset_of!(ArmStateFrame, pressure_pa),
        ];
        assert_eq!(offsets, [0, 4, 8, 16, 24, 28, 32, 40, 64, 88, 112, 120]);
    }

    #[test]
    fn frames_arrive_in_order_and_a_slow_reader_loses_only_the_oldest() {
        let settings = isolated("frames");
        let mut publisher = FramePublisher::<ipc_threadsafe::Service>::open(&settings, ArmId(3)).unwrap();
        let mut reader = FrameSubscriber::<ipc_threadsafe::Service>::open(&settings, ArmId(3)).unwrap();
        let n = FRAME_READER_BUFFER as u64 * 3;
        for seq in 1..=n {
            publisher.send(&frame(seq)).unwrap();
        }
        let mut seen = Vec::new();
        while let Some(f) = reader.take_next().unwrap() {
            seen.push(f);
        }
        let seqs: Vec<u64> = seen.iter().map(|f| f.seq).collect();
        assert_eq!(seqs.len(), FRAME_READER_BUFFER);
        assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{seqs:?}");
        assert_eq!(*seqs.last().unwrap(), n);
        let last = seen.last().unwrap();
        assert_eq!((last.version, last.arm, last.phase, last.target_apple), (1, 3, 2, 42));
        assert_eq!(last.motor_deg, [1.0, 2.0, 3.0]);
        // A reader that comes late gets the newest frame from history.
        let mut late = FrameSubscriber::<ipc_threadsafe::Service>::open(&settings, ArmId(3)).unwrap();
        publisher.send(&frame(n + 1)).unwrap();
        let mut got = Vec::new();
        while let Some(f) = late.take_next().unwrap() {
            got.push(f.seq);
        }
        assert!(got.ends_with(&[n + 1]), "{got:?}");
        assert!(got.windows(2).all(|w| w[1] > w[0]), "{got:?}");
    }

    #[test]
    fn a_second_publisher_for_one_arm_is_refused() {
        let settings = isolated("frames-one");
        let _a = FramePublisher::<ipc_threadsafe::Service>::open(&settings, ArmId(1)).unwrap();
        assert!(FramePublisher::<ipc_threadsafe::Service>::open(&settings, ArmId(1)).is_err());
    }
}
