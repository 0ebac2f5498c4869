//! The full-rate frame path adds no heap allocation of its own per frame:
//! the agent's sink (convert, loan, write, send, notify) and a reader's
//! receive allocate exactly what raw iceoryx2 `loan_uninit` + `send` of the
//! same frame allocate, measured in the same run. (iceoryx2 0.10 itself
//! allocates and frees one small block per loan; see docs/results/deployment.md.)
//! A test binary of its own, since the counting allocator is global.

// Its measuring helper unwraps iceoryx2 calls: a panic there is the failure.
#![allow(clippy::unwrap_used)]

use iceoryx2::prelude::*;
use vinebank_iceoryx2::{ArmStateFrame, BusSettings, FramePublisher, FrameSubscriber};
use vinebank_msg::{AppleId, ArmId, ArmPhase, StateFrame};
use vinebank_transport::StateFrameSink;

const FRAMES: u64 = 10_000;

fn state(seq: u64) -> StateFrame {
    StateFrame {
        arm: ArmId(0),
        seq,
        time_s: 0.0,
        phase: ArmPhase::Aim,
        faults: 0,
        target_apple: Some(AppleId(1)),
        measured: [0.5, 10.0, 45.0],
        set_point: [0.6, 11.0, 46.0],
        motor_deg: [0.0; 3],
        length_motor_deg: 0.0,
        pressure_pa: 40_000.0,
    }
}

/// Allocations per frame of raw iceoryx2: loan, write, send, receive.
fn raw_iceoryx2_allocations_per_frame() -> u64 {
    let mut config = Config::default();
    config.global.prefix = FileName::new(format!("vbt{}_raw_", std::process::id()).as_bytes()).unwrap();
    let node = NodeBuilder::new().config(&config).create::<ipc_threadsafe::Service>().unwrap();
    let service = node
        .service_builder(&ServiceName::new("raw/state").unwrap())
        .publish_subscribe::<ArmStateFrame>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(16)
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = service.subscriber_builder().create().unwrap();
    let frame = ArmStateFrame::from(&state(1));
    for _ in 0..10 {
        publisher.loan_uninit().unwrap().write_payload(frame).send().unwrap();
        while subscriber.receive().unwrap().is_some() {}
    }
    let info = allocation_counter::measure(|| {
        for _ in 0..FRAMES {
            publisher.loan_uninit().unwrap().write_payload(frame).send().unwrap();
            while subscriber.receive().unwrap().is_some() {}
        }
    });
    info.count_total / FRAMES
}

#[test]
fn the_frame_path_allocates_nothing_beyond_raw_iceoryx2() {
    let settings = BusSettings::new("no-alloc").with_prefix(&format!("vbt{}_na_", std::process::id()));
    let mut publisher = FramePublisher::<ipc_threadsafe::Service>::open(&settings, ArmId(0)).unwrap();
    let mut reader = FrameSubscriber::<ipc_threadsafe::Service>::open(&settings, ArmId(0)).unwrap();
    let mut seq = 0;
    // Warm up: first calls may set up lazily.
    for _ in 0..10 {
        seq += 1;
        publisher.send(&state(seq)).unwrap();
        while reader.take_next().unwrap().is_some() {}
    }
    let mut read = 0u64;
    let info = allocation_counter::measure(|| {
        for _ in 0..FRAMES {
            seq += 1;
            publisher.send(&state(seq)).unwrap();
            while let Some(f) = reader.take_next().unwrap() {
                read += u64::from(f.seq == seq);
            }
        }
    });
    assert_eq!(read, FRAMES, "every frame read, in turn");
    let raw = raw_iceoryx2_allocations_per_frame();
    assert_eq!(info.count_total, raw * FRAMES, "vinebank's path: {info:?}; raw iceoryx2: {raw} per frame");
    assert_eq!(info.count_current, 0, "nothing kept");
    drop((publisher, reader));
    let _ = vinebank_iceoryx2::remove_prefix_files(&settings.prefix);
    let _ = vinebank_iceoryx2::remove_prefix_files(&format!("vbt{}_raw_", std::process::id()));
}
