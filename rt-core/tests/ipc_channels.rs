//! Channel behaviour the design relies on: publishers never block, runs are isolated, a late subscriber
//! sees the newest sample, the subscriber limit of a real-time channel holds, payload types are checked.

mod ipc_common;

use std::sync::mpsc;
use std::time::Duration;

use ipc_common::{run_id, TEN_S_NS};
use rt_core::contract::channels::{Channel, EventChannel};
use rt_core::contract::payloads::{InterlockV1, SensorsV1, StatusV3};
use rt_core::ipc::{list_run_services, IpcError, Role, RunNode, RunServices};

fn sensors(tick: u64) -> SensorsV1 {
    SensorsV1 {
        tick,
        ..Default::default()
    }
}

#[test]
fn a_full_subscriber_queue_never_blocks_the_publisher() {
    const N: u64 = 20_000;
    let run = run_id("no-block");
    let (done_tx, done_rx) = mpsc::channel();
    let sender = {
        let run = run.clone();
        std::thread::spawn(move || {
            let node = RunNode::open(&run, Role::Plant).unwrap();
            // Two subscribers that never read: every send finds both queues full after 4 samples.
            let mut a = node.tick_subscriber::<SensorsV1>(Channel::Sensors).unwrap();
            let b = node.subscriber::<SensorsV1>(Channel::Sensors).unwrap();
            let mut p = node.publisher::<SensorsV1>(Channel::Sensors).unwrap();
            for k in 0..N {
                let delivered = p.send(&sensors(k)).unwrap();
                assert_eq!(
                    delivered, 2,
                    "tick {k}: delivered to both, overwriting their oldest"
                );
            }
            done_tx.send(()).unwrap();
            // What is left in a queue: the newest samples, in order.
            let queue = Channel::Sensors.spec().subscriber_buffer as u64;
            let mut left = Vec::new();
            while let Some(l) = a.take_newest().unwrap() {
                left.push(l.tick);
            }
            assert_eq!(left, vec![N - 1], "take_newest skips to the newest");
            assert_eq!(a.older_dropped(), queue - 1);
            drop(b);
        })
    };
    // A blocking publisher would never get here: fail after 60 s instead of hanging the test run.
    done_rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the publisher finished 20000 sends into full queues");
    sender.join().expect("sender thread");
}

#[test]
fn two_runs_do_not_see_each_other() {
    let run_a = run_id("iso-a");
    let run_b = run_id("iso-b");
    let node_a = RunNode::open(&run_a, Role::Tool).unwrap();
    let node_b = RunNode::open(&run_b, Role::Tool).unwrap();
    let mut sub_a = node_a
        .tick_subscriber::<SensorsV1>(Channel::Sensors)
        .unwrap();
    let mut sub_b = node_b
        .tick_subscriber::<SensorsV1>(Channel::Sensors)
        .unwrap();
    let mut pub_a = node_a.publisher::<SensorsV1>(Channel::Sensors).unwrap();
    let mut pub_b = node_b.publisher::<SensorsV1>(Channel::Sensors).unwrap();
    assert_eq!(pub_a.send(&sensors(100)).unwrap(), 1);
    assert_eq!(pub_b.send(&sensors(200)).unwrap(), 1);
    assert_eq!(sub_a.take_newest().unwrap().map(|s| s.tick), Some(100));
    assert_eq!(sub_b.take_newest().unwrap().map(|s| s.tick), Some(200));
    assert_eq!(sub_a.received(), 1);
    assert_eq!(sub_b.received(), 1);
    let names_a = list_run_services(&run_a).unwrap();
    assert_eq!(names_a, vec![format!("eha/{run_a}/sensors")]);
    assert!(list_run_services(&run_b)
        .unwrap()
        .iter()
        .all(|n| n.starts_with(&format!("eha/{run_b}/"))));
}

#[test]
fn a_late_subscriber_sees_the_newest_sample() {
    let run = run_id("late-sub");
    let node = RunNode::open(&run, Role::Supervisor).unwrap();
    let mut p = node.publisher::<InterlockV1>(Channel::Interlock).unwrap();
    for hb in 1..=10 {
        p.send(&InterlockV1 {
            supervisor_heartbeat: hb,
            latched: 1,
            ..Default::default()
        })
        .unwrap();
    }
    let late_node = RunNode::open(&run, Role::Plant).unwrap();
    let mut sub = late_node
        .subscriber::<InterlockV1>(Channel::Interlock)
        .unwrap();
    assert_eq!(
        sub.latest().unwrap(),
        None,
        "history arrives when the publisher connects"
    );
    p.wait_for_subscribers(1, TEN_S_NS).unwrap();
    let got = sub.latest().unwrap().expect("the history sample");
    assert_eq!(got.supervisor_heartbeat, 10);
    assert!(got.is_latched());
    p.send(&InterlockV1 {
        supervisor_heartbeat: 11,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(
        sub.latest().unwrap().map(|i| i.supervisor_heartbeat),
        Some(11)
    );
    // latest() keeps the newest across calls when nothing new came.
    assert_eq!(
        sub.latest().unwrap().map(|i| i.supervisor_heartbeat),
        Some(11)
    );
    assert_eq!(sub.received(), 2);
}

#[test]
fn real_time_channels_admit_only_the_subscribers_known_at_start() {
    let run = run_id("limits");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let max = Channel::StatusPlant.spec().max_subscribers;
    let _kept: Vec<_> = (0..max)
        .map(|_| node.subscriber::<StatusV3>(Channel::StatusPlant).unwrap())
        .collect();
    match node.subscriber::<StatusV3>(Channel::StatusPlant) {
        Err(IpcError::SubscriberCreate { .. }) => {}
        other => panic!("a subscriber beyond the limit of {max} was admitted: {other:?}"),
    }
    // Single publisher.
    let _p = node.publisher::<StatusV3>(Channel::StatusPlant).unwrap();
    assert!(matches!(
        node.publisher::<StatusV3>(Channel::StatusPlant),
        Err(IpcError::PublisherCreate { .. })
    ));
}

#[test]
fn a_channel_refuses_the_wrong_payload_type() {
    let run = run_id("mismatch");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    match node.publisher::<StatusV3>(Channel::Sensors) {
        Err(IpcError::PayloadMismatch {
            expected,
            requested,
            ..
        }) => {
            assert_eq!((expected, requested), ("eha::SensorsV1", "eha::StatusV3"));
        }
        other => panic!("expected a payload mismatch, got {other:?}"),
    }
}

#[test]
fn run_services_creates_every_service_and_holds_them() {
    let run = run_id("services");
    let node = RunNode::open(&run, Role::Supervisor).unwrap();
    let services = RunServices::create(&node).unwrap();
    let mut want: Vec<String> = Channel::ALL.iter().map(|c| run.service_name(*c)).collect();
    want.extend(EventChannel::ALL.iter().map(|e| run.event_name(*e)));
    want.sort();
    assert_eq!(list_run_services(&run).unwrap(), want);
    drop(services);
    assert_eq!(list_run_services(&run).unwrap(), Vec::<String>::new());
}

#[test]
fn an_event_service_that_cannot_be_opened_or_listened_to_is_named_in_the_error() {
    let run = run_id("event-clash");
    let name = run.event_name(EventChannel::SampleReady);
    // Another node holds the event service open for itself alone: opening it fails.
    let other = RunNode::open(&run, Role::Tool).unwrap();
    let squatter = other
        .node()
        .service_builder(&name.as_str().try_into().unwrap())
        .event()
        .max_nodes(1)
        .create()
        .unwrap();
    let node = RunNode::open(&run, Role::Monitor).unwrap();
    let err = node.listener(EventChannel::SampleReady).unwrap_err();
    assert!(matches!(err, IpcError::EventOpen { .. }), "{err:?}");
    assert!(err.to_string().contains(&name), "{err}");
    drop(squatter);
    drop(other);
    // The one listener the service admits is taken: a second one fails, naming the service.
    let first = node.listener(EventChannel::SampleReady).unwrap();
    let err = node.listener(EventChannel::SampleReady).unwrap_err();
    assert!(matches!(err, IpcError::ListenerCreate { .. }), "{err:?}");
    assert!(err.to_string().contains(&name), "{err}");
    drop(first);
}
