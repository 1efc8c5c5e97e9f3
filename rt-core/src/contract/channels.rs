//! The channels of docs/DESIGN.md section 3 and their service names: `eha/<run-id>/sensors`, `.../commands`,
//! `.../status/plant`, `.../status/control`, `.../interlock`, `.../telemetry`.
//!
//! Runs are isolated by the run id in the service names, with iceoryx2's default configuration, so the
//! standard `iox2` CLI sees every run and two runs never see each other's samples.
//!
//! Each channel's quality of service is a [`ChannelSpec`], with the reason for each number beside it. All
//! channels share three rules: safe overflow on (a full subscriber buffer drops its oldest sample, the
//! publisher never waits), a single publisher, and a subscriber count fixed at start on the real-time
//! channels (a subscriber that connects later makes the real-time publisher do the connection work inside its
//! loop; monitors attach to the supervisor's `telemetry` relay instead).

use std::fmt;

use super::payloads::{CommandsV2, InterlockV1, Payload, SensorsV1, StatusV3, TelemetryV2};

/// First component of every service name of the project.
pub const SERVICE_ROOT: &str = "eha";

/// Longest run id accepted. iceoryx2 hashes service names into its file names (SHA-1, 40 hex digits), so the
/// run id does not lengthen any path or socket name; the limit keeps names readable in `iox2 service list`
/// and far inside iceoryx2's 255-byte service-name limit (`eha/` + id + `/status/control` <= 83 bytes).
pub const RUN_ID_MAX_LEN: usize = 64;

/// Why a run id was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RunIdError {
    #[error("run id is empty (letters, digits and dashes, at most {RUN_ID_MAX_LEN})")]
    Empty,
    #[error("run id `{id}` is {len} characters long (at most {RUN_ID_MAX_LEN})")]
    TooLong { id: String, len: usize },
    #[error("run id `{id}`: character {index} `{c}` is not a letter, digit or dash")]
    BadCharacter { id: String, index: usize, c: char },
    #[error("run id `{id}` must start and end with a letter or digit")]
    BadDash { id: String },
}

/// A validated run id: ASCII letters, digits and inner dashes, 1 to [`RUN_ID_MAX_LEN`] characters. The
/// characters allowed are safe in a service name, a file name and a shell word.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RunId(String);

impl RunId {
    /// Checks `id`.
    pub fn new(id: &str) -> Result<RunId, RunIdError> {
        if id.is_empty() {
            return Err(RunIdError::Empty);
        }
        let len = id.chars().count();
        if len > RUN_ID_MAX_LEN {
            return Err(RunIdError::TooLong {
                id: id.to_string(),
                len,
            });
        }
        if let Some((index, c)) = id
            .chars()
            .enumerate()
            .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '-'))
        {
            return Err(RunIdError::BadCharacter {
                id: id.to_string(),
                index,
                c,
            });
        }
        if id.starts_with('-') || id.ends_with('-') {
            return Err(RunIdError::BadDash { id: id.to_string() });
        }
        Ok(RunId(id.to_string()))
    }

    /// A fresh id unique on this machine for as long as it runs: `<prefix>-<pid in hex>-<monotonic ns in
    /// hex>`. `prefix` is reduced to its letters, digits and dashes (and to 24 characters); an empty result
    /// becomes `run`.
    pub fn unique(prefix: &str) -> RunId {
        let mut p: String = prefix
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-')
            .take(24)
            .collect();
        let trimmed = p.trim_matches('-');
        if trimmed.is_empty() {
            p = "run".to_string();
        } else {
            p = trimmed.to_string();
        }
        let id = format!(
            "{p}-{:x}-{:x}",
            std::process::id(),
            latency::baseline::monotonic_now_ns()
        );
        // Cannot fail: the prefix was filtered to the allowed characters and 24 + 1 + 8 + 1 + 16 <= 64.
        RunId(id)
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// `eha/<run-id>/`, the prefix every service of this run starts with.
    pub fn service_prefix(&self) -> String {
        format!("{SERVICE_ROOT}/{}/", self.0)
    }

    /// The full service name of event service `event` in this run, e.g. `eha/r42/sample-ready`.
    pub fn event_name(&self, event: EventChannel) -> String {
        format!("{SERVICE_ROOT}/{}/{}", self.0, event.suffix())
    }

    /// The full service name of `channel` in this run, e.g. `eha/r42/sensors`.
    pub fn service_name(&self, channel: Channel) -> String {
        format!("{SERVICE_ROOT}/{}/{}", self.0, channel.suffix())
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for RunId {
    type Err = RunIdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RunId::new(s)
    }
}

/// The services of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// `sensors`: plant -> controller, [`SensorsV1`], 10 kHz.
    Sensors,
    /// `commands`: controller -> plant, [`CommandsV2`], 10 kHz.
    Commands,
    /// `status/plant`: plant -> supervisor, [`StatusV3`], 1 kHz.
    StatusPlant,
    /// `status/control`: controller -> supervisor, [`StatusV3`], 1 kHz.
    StatusControl,
    /// `interlock`: supervisor -> all, [`InterlockV1`], on event then 1 kHz.
    Interlock,
    /// `telemetry`: supervisor -> any subscriber, [`TelemetryV2`], 1 kHz.
    Telemetry,
}

impl Channel {
    pub const ALL: [Channel; 6] = [
        Channel::Sensors,
        Channel::Commands,
        Channel::StatusPlant,
        Channel::StatusControl,
        Channel::Interlock,
        Channel::Telemetry,
    ];

    /// The name under the run's prefix.
    pub const fn suffix(self) -> &'static str {
        match self {
            Channel::Sensors => "sensors",
            Channel::Commands => "commands",
            Channel::StatusPlant => "status/plant",
            Channel::StatusControl => "status/control",
            Channel::Interlock => "interlock",
            Channel::Telemetry => "telemetry",
        }
    }

    /// The iceoryx2 type name of the channel's payload.
    pub const fn type_name(self) -> &'static str {
        match self {
            Channel::Sensors => SensorsV1::TYPE_NAME,
            Channel::Commands => CommandsV2::TYPE_NAME,
            Channel::StatusPlant | Channel::StatusControl => StatusV3::TYPE_NAME,
            Channel::Interlock => InterlockV1::TYPE_NAME,
            Channel::Telemetry => TelemetryV2::TYPE_NAME,
        }
    }

    /// The channel's quality of service.
    pub const fn spec(self) -> ChannelSpec {
        match self {
            Channel::Sensors => SENSORS,
            Channel::Commands => COMMANDS,
            Channel::StatusPlant | Channel::StatusControl => STATUS,
            Channel::Interlock => INTERLOCK,
            Channel::Telemetry => TELEMETRY,
        }
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.suffix())
    }
}

/// The event services of a run (docs/DESIGN.md section 3): notifications without payload that release a waiter.
/// A notification is a hint, never a count: notifications coalesce while one is pending, so the waiter always
/// looks at the data channel after it wakes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventChannel {
    /// `sample-ready`: plant -> controller, every tick in every two-process mode. The plant notifies it right
    /// after publishing y_k; the controller, blocked on it, wakes and answers.
    SampleReady,
    /// `command-ready`: controller -> plant, lockstep only. The plant's lockstep wait for u_{k-1}.
    CommandReady,
}

impl EventChannel {
    pub const ALL: [EventChannel; 2] = [EventChannel::SampleReady, EventChannel::CommandReady];

    /// The name under the run's prefix.
    pub const fn suffix(self) -> &'static str {
        match self {
            EventChannel::SampleReady => "sample-ready",
            EventChannel::CommandReady => "command-ready",
        }
    }
}

impl fmt::Display for EventChannel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.suffix())
    }
}

/// Quality of service of the event services, the same for both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventSpec {
    /// One notifier: the one process that publishes the data channel.
    pub max_notifiers: usize,
    /// One listener: the one process that waits. A second listener would make `notify` send one datagram
    /// more per tick, and one that connected late would make the notifier do connection work in its loop.
    pub max_listeners: usize,
    /// The two processes, the supervisor's node (which creates the service) and one spare for a tool.
    pub max_nodes: usize,
    /// Only event id 0 is used.
    pub event_id_max: usize,
}

/// The settings of both event services.
pub const EVENTS: EventSpec = EventSpec {
    max_notifiers: 1,
    max_listeners: 1,
    max_nodes: 4,
    event_id_max: 0,
};

/// Quality of service of one channel, applied identically by every side that opens it (iceoryx2 refuses to
/// open a service whose settings are weaker than those requested).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Samples each subscriber's queue holds; with safe overflow the oldest is dropped when it is full.
    pub subscriber_buffer: usize,
    /// Newest samples the publisher keeps and hands to a subscriber that connects later.
    pub history: usize,
    /// Publishers the service admits.
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Nodes (processes, threads with a node) that may open the service at once.
    pub max_nodes: usize,
    /// Samples a subscriber may hold at once (ours copy a payload out and release it at once: 1 is used).
    pub subscriber_max_borrowed: usize,
    /// Samples a publisher may have on loan at once (ours loan, write and send one: 1 is used).
    pub publisher_max_loaned: usize,
}

/// `sensors`.
pub const SENSORS: ChannelSpec = ChannelSpec {
    // The controller needs y_k at its release and skips to the newest after a stall of its own. Four samples
    // keep y_k findable when it runs up to three periods late (a plant catching up publishes back to back),
    // while bounding what it drains per tick; older samples are worthless to it.
    subscriber_buffer: 4,
    // A subscriber that connects after the plant's first publication (a restarted tool, a test) still sees
    // the newest sample at once; one is enough since only the newest matters.
    history: 1,
    // One plant.
    max_publishers: 1,
    // The controller plus one supervisor-side reader (a liveness check or a test). Nothing else: monitors
    // use `telemetry`, so the plant's loop never does connection work for a newcomer.
    max_subscribers: 2,
    max_nodes: NODES_FOR_KNOWN_PEERS,
    subscriber_max_borrowed: 2,
    publisher_max_loaned: 1,
};

/// `commands`.
pub const COMMANDS: ChannelSpec = ChannelSpec {
    // The plant needs u_{k} at tick k+1; a catch-up after a host stall applies several ticks back to back, and
    // four commands cover the commands it can still use. More would only be drained and dropped.
    subscriber_buffer: 4,
    // As for sensors: the newest command is there for a reader that connects late.
    history: 1,
    // One controller.
    max_publishers: 1,
    // The plant plus one supervisor-side reader.
    max_subscribers: 2,
    max_nodes: NODES_FOR_KNOWN_PEERS,
    subscriber_max_borrowed: 2,
    publisher_max_loaned: 1,
};

/// `status/plant` and `status/control`.
pub const STATUS: ChannelSpec = ChannelSpec {
    // Counters are totals and the heartbeat a counter, so only the newest status matters; two samples let the
    // supervisor, polling at its own pace, always find the newest without ever holding up the publisher.
    subscriber_buffer: 2,
    // The supervisor may open its subscriber after the process published "starting": it must see it.
    history: 1,
    // One process per status channel.
    max_publishers: 1,
    // The supervisor plus one spare (a test, a second supervisor-side thread); fixed at start because the
    // publisher is a real-time loop.
    max_subscribers: 2,
    max_nodes: NODES_FOR_KNOWN_PEERS,
    subscriber_max_borrowed: 2,
    publisher_max_loaned: 1,
};

/// `interlock`.
pub const INTERLOCK: ChannelSpec = ChannelSpec {
    // Every sample is the complete latched state, so the newest is all a process needs; two keep the newest
    // available while the publisher writes the next.
    subscriber_buffer: 2,
    // A process that opens its subscriber after the latch (or after the anchor was published) must see the
    // current state at once, not 1 ms later.
    history: 1,
    // The supervisor is the single publisher: the interlock has one authority.
    max_publishers: 1,
    // Plant and controller, plus monitors: the publisher is the supervisor, not a real-time loop, so a
    // newcomer costs no real-time work.
    max_subscribers: 8,
    max_nodes: NODES_FOR_MONITORS,
    subscriber_max_borrowed: 2,
    publisher_max_loaned: 1,
};

/// `telemetry`.
pub const TELEMETRY: ChannelSpec = ChannelSpec {
    // A monitor polling at 60 Hz or faster still sees every 1 kHz sample (16 ms of samples); a slower one
    // loses the oldest, never blocking the relay.
    subscriber_buffer: 16,
    // A monitor that starts mid-run shows the newest values at once.
    history: 1,
    // The supervisor's relay.
    max_publishers: 1,
    // Monitors come and go (`eha top`, `iox2`, user programs): this is the channel they attach to.
    max_subscribers: 16,
    max_nodes: NODES_FOR_MONITORS,
    subscriber_max_borrowed: 2,
    publisher_max_loaned: 1,
};

/// Nodes on a channel with known peers: publisher, subscribers, the supervisor's node (which creates the
/// services) and one spare for a tool that only reads the service's details.
const NODES_FOR_KNOWN_PEERS: usize = 6;
/// Nodes on a channel monitors attach to: one per subscriber, the publisher, and spares.
const NODES_FOR_MONITORS: usize = 20;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_accept_letters_digits_inner_dashes() {
        for ok in [
            "a",
            "r42",
            "test-ipc-roundtrip",
            "A-b-9",
            &"x".repeat(RUN_ID_MAX_LEN),
        ] {
            assert_eq!(RunId::new(ok).map(|r| r.to_string()), Ok(ok.to_string()));
        }
    }

    #[test]
    fn run_ids_refuse_what_breaks_a_name() {
        assert_eq!(RunId::new(""), Err(RunIdError::Empty));
        assert!(matches!(
            RunId::new(&"x".repeat(RUN_ID_MAX_LEN + 1)),
            Err(RunIdError::TooLong { len, .. }) if len == RUN_ID_MAX_LEN + 1
        ));
        for (bad, index, c) in [
            ("a/b", 1, '/'),
            ("a b", 1, ' '),
            ("run_1", 3, '_'),
            ("é", 0, 'é'),
            ("a.b", 1, '.'),
        ] {
            assert_eq!(
                RunId::new(bad),
                Err(RunIdError::BadCharacter {
                    id: bad.to_string(),
                    index,
                    c
                })
            );
        }
        assert!(matches!(RunId::new("-a"), Err(RunIdError::BadDash { .. })));
        assert!(matches!(RunId::new("a-"), Err(RunIdError::BadDash { .. })));
    }

    #[test]
    fn service_names_follow_the_design() {
        let r = RunId::new("r1").unwrap();
        let names: Vec<String> = Channel::ALL.iter().map(|c| r.service_name(*c)).collect();
        assert_eq!(
            names,
            [
                "eha/r1/sensors",
                "eha/r1/commands",
                "eha/r1/status/plant",
                "eha/r1/status/control",
                "eha/r1/interlock",
                "eha/r1/telemetry"
            ]
        );
        assert!(names.iter().all(|n| n.starts_with(&r.service_prefix())));
        assert_eq!(
            r.event_name(EventChannel::SampleReady),
            "eha/r1/sample-ready"
        );
        assert_eq!(
            r.event_name(EventChannel::CommandReady),
            "eha/r1/command-ready"
        );
        let longest = RunId::new(&"x".repeat(RUN_ID_MAX_LEN)).unwrap();
        assert!(longest.service_name(Channel::StatusControl).len() <= 83);
    }

    #[test]
    fn unique_ids_are_valid_and_differ() {
        let a = RunId::unique("test ipc/étrange");
        let b = RunId::unique("test ipc/étrange");
        assert_ne!(a, b);
        assert!(RunId::new(a.as_str()).is_ok(), "{a}");
        assert!(a.as_str().starts_with("testipctrange-"), "{a}");
        assert!(RunId::unique("--").as_str().starts_with("run-"));
        assert!(RunId::new(RunId::unique(&"p".repeat(100)).as_str()).is_ok());
    }

    #[test]
    fn specs_keep_the_rules_of_the_design() {
        for c in Channel::ALL {
            let s = c.spec();
            assert_eq!(s.max_publishers, 1, "{c}: single publisher");
            assert!(s.history <= s.subscriber_buffer, "{c}");
            assert!(s.max_nodes > s.max_subscribers, "{c}");
            assert!(s.subscriber_buffer >= 2, "{c}");
        }
        // Real-time publishers serve a known, small set of subscribers.
        for c in [
            Channel::Sensors,
            Channel::Commands,
            Channel::StatusPlant,
            Channel::StatusControl,
        ] {
            assert!(c.spec().max_subscribers <= 2, "{c}");
        }
        assert_eq!(Channel::StatusPlant.type_name(), "eha::StatusV3");
        assert_eq!(Channel::Telemetry.type_name(), "eha::TelemetryV2");
    }
}
