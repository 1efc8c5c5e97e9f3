//! Every payload type crosses a channel between two threads (two nodes, as two processes would) with every
//! byte intact.

mod ipc_common;

use ipc_common::{bytes, patterned, receive_within_10s, run_id, TEN_S_NS};
use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::payloads::{
    CommandsV2, InterlockV1, Payload, SensorsV1, StatusV3, TelemetryV2,
};
use rt_core::ipc::{Role, RunNode};

/// Sends as many patterned samples of `T` as the channel's queue holds (at most 3) from one thread and
/// receives them on another.
fn round_trip<T: Payload>(run: &RunId, channel: Channel) {
    let n = channel.spec().subscriber_buffer.min(3);
    let sent: Vec<T> = (0..n as u8).map(|i| patterned::<T>(i * 31 + 1)).collect();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let receiver = {
        let run = run.clone();
        std::thread::spawn(move || -> Vec<T> {
            let node = RunNode::open(&run, Role::Control).expect("receiver node");
            let mut sub = node.subscriber::<T>(channel).expect("subscriber");
            ready_tx.send(()).expect("tell the sender");
            (0..n)
                .map(|_| {
                    receive_within_10s(&mut sub)
                        .expect("receive")
                        .expect("a sample within 10 s")
                })
                .collect()
        })
    };
    ready_rx.recv().expect("receiver ready");
    let node = RunNode::open(run, Role::Plant).expect("sender node");
    let mut publisher = node.publisher::<T>(channel).expect("publisher");
    publisher
        .wait_for_subscribers(1, TEN_S_NS)
        .expect("the subscriber connects");
    for v in &sent {
        assert_eq!(
            publisher.send(v).expect("send"),
            1,
            "delivered to one subscriber"
        );
    }
    assert_eq!(publisher.sent(), n as u64);
    let got = receiver.join().expect("receiver thread");
    assert_eq!(got.len(), n);
    for (s, g) in sent.iter().zip(&got) {
        assert_eq!(
            bytes(s),
            bytes(g),
            "{}: bytes changed in transit",
            T::TYPE_NAME
        );
    }
}

#[test]
fn every_payload_type_arrives_intact() {
    let run = run_id("roundtrip");
    round_trip::<SensorsV1>(&run, Channel::Sensors);
    round_trip::<CommandsV2>(&run, Channel::Commands);
    round_trip::<StatusV3>(&run, Channel::StatusPlant);
    round_trip::<StatusV3>(&run, Channel::StatusControl);
    round_trip::<InterlockV1>(&run, Channel::Interlock);
    round_trip::<TelemetryV2>(&run, Channel::Telemetry);
}

#[test]
fn named_fields_survive_too() {
    let run = run_id("fields");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let mut sub = node.subscriber::<SensorsV1>(Channel::Sensors).unwrap();
    let mut publisher = node.publisher::<SensorsV1>(Channel::Sensors).unwrap();
    let s = SensorsV1 {
        tick: 123_456_789,
        release_ns: 1_000_000_007,
        x_jack_m: -0.012_5,
        theta_resolver_rad: f64::NAN, // a lost reading travels as NaN
        p1_pa: 2.0e7,
        status_flags: rt_core::contract::payloads::plant_flags::RESOLVER_LOST,
        ..Default::default()
    };
    publisher.send(&s).unwrap();
    let got = sub
        .receive()
        .unwrap()
        .expect("same thread: the sample is there at once");
    assert_eq!(got.tick, 123_456_789);
    assert_eq!(got.release_ns, 1_000_000_007);
    assert_eq!(got.x_jack_m, -0.012_5);
    assert!(got.theta_resolver_rad.is_nan());
    assert_eq!(got.p1_pa, 2.0e7);
    assert_eq!(got.status_flags, 1 << 3);
}
