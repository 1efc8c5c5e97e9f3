//! Counting proof (docs/DESIGN.md section 8): the channel layer allocates nothing of its own on the send and
//! receive paths. iceoryx2 0.10 makes one heap allocation per loan (the reference-counted state of the loaned
//! chunk); it is measured here on a raw iceoryx2 publisher and reported separately, and our `send` must cost
//! exactly that and nothing more.

mod ipc_common;

use iceoryx2::prelude::*;
use ipc_common::run_id;
use latency::alloc::{counting_active, thread_allocs, CountingAlloc};
use rt_core::contract::channels::Channel;
use rt_core::contract::payloads::{CommandsV2, InterlockV1, SensorsV1};
use rt_core::ipc::{Role, RunNode};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const N: u64 = 2_000;

#[test]
fn send_and_receive_allocate_nothing_beyond_iceoryx2s_loan() {
    assert!(
        counting_active(),
        "the counting allocator must be installed"
    );
    let run = run_id("no-alloc");
    let node = RunNode::open(&run, Role::Tool).unwrap();
    let mut sensors_sub = node.tick_subscriber::<SensorsV1>(Channel::Sensors).unwrap();
    let mut sensors_pub = node.publisher::<SensorsV1>(Channel::Sensors).unwrap();
    let mut commands_sub = node
        .tick_subscriber::<CommandsV2>(Channel::Commands)
        .unwrap();
    let mut commands_pub = node.publisher::<CommandsV2>(Channel::Commands).unwrap();
    let mut il_sub = node.subscriber::<InterlockV1>(Channel::Interlock).unwrap();
    let mut il_pub = node.publisher::<InterlockV1>(Channel::Interlock).unwrap();

    // Raw iceoryx2, same payload, same process: what one loan-write-send costs in iceoryx2 itself.
    let raw_name = format!("eha/{run}/raw");
    let raw_service = node
        .node()
        .service_builder(&ServiceName::new(&raw_name).unwrap())
        .publish_subscribe::<SensorsV1>()
        .open_or_create()
        .unwrap();
    let raw_pub = raw_service.publisher_builder().create().unwrap();
    let raw_sub = raw_service.subscriber_builder().create().unwrap();

    // Warm-up: connections made, every chunk used once.
    for k in 0..100 {
        sensors_pub
            .send(&SensorsV1 {
                tick: k,
                ..Default::default()
            })
            .unwrap();
        commands_pub
            .send(&CommandsV2 {
                tick: k,
                ..Default::default()
            })
            .unwrap();
        il_pub.send(&InterlockV1::default()).unwrap();
        raw_pub.send_copy(SensorsV1::default()).unwrap();
        sensors_sub.take_tick(k).unwrap();
        commands_sub.take_tick(k).unwrap();
        il_sub.latest().unwrap();
        while raw_sub.receive().unwrap().is_some() {}
    }

    let mut raw_send = 0;
    let mut raw_receive = 0;
    let mut our_send = 0;
    let mut our_receive = 0;
    for k in 100..100 + N {
        let a = thread_allocs();
        raw_pub
            .loan_uninit()
            .unwrap()
            .write_payload(SensorsV1 {
                tick: k,
                ..Default::default()
            })
            .send()
            .unwrap();
        let b = thread_allocs();
        let got = raw_sub.receive().unwrap().map(|s| s.payload().tick);
        let c = thread_allocs();
        assert_eq!(got, Some(k));
        raw_send += b - a;
        raw_receive += c - b;

        let a = thread_allocs();
        sensors_pub
            .send(&SensorsV1 {
                tick: k,
                ..Default::default()
            })
            .unwrap();
        commands_pub
            .send(&CommandsV2 {
                tick: k,
                ..Default::default()
            })
            .unwrap();
        il_pub
            .send(&InterlockV1 {
                supervisor_heartbeat: k,
                ..Default::default()
            })
            .unwrap();
        let b = thread_allocs();
        let found = sensors_sub.take_tick(k).unwrap();
        let missing = commands_sub.take_tick(k + 1).unwrap(); // the not-found path
        let interlock = il_sub.latest().unwrap();
        let newest = commands_sub.take_newest().unwrap();
        let c = thread_allocs();
        assert!(found.is_found());
        assert!(!missing.is_found());
        assert_eq!(missing.newest_older.map(|x| x.tick), Some(k));
        assert_eq!(interlock.map(|i| i.supervisor_heartbeat), Some(k));
        assert_eq!(newest, None);
        our_send += b - a;
        our_receive += c - b;
    }
    let per = |n: u64| n as f64 / N as f64;
    eprintln!(
        "allocations per call: raw iceoryx2 loan+send {:.3}, raw receive {:.3}; ours: 3 sends {:.3}, \
         4 receives {:.3}",
        per(raw_send),
        per(raw_receive),
        per(our_send),
        per(our_receive)
    );
    // Our three sends cost exactly three iceoryx2 loans.
    assert_eq!(
        our_send,
        3 * raw_send,
        "the send path allocates beyond iceoryx2's loan"
    );
    assert_eq!(our_receive, 0, "the receive path allocates");
    assert_eq!(
        raw_receive, 0,
        "iceoryx2's receive allocates (a new upstream behaviour)"
    );
    // Positive control: the counter sees allocations on this thread.
    let before = thread_allocs();
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(thread_allocs() > before);
    drop(v);
}
