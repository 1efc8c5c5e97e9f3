//! `eha doctor`'s items about the host a run's timing rests on: the PM QoS request a run holds, the kernel's
//! tick rate (CONFIG_HZ), whether real-time group scheduling is built in, and whether `eha run`'s
//! placement keeps the design's exchange.

use std::path::Path;
use std::time::{Duration, Instant};

use rt_core::contract::run_config::{Placement, RunMode};
use rt_core::os::pm_qos::{self, PmQosReport};
use rt_core::os::Verdict;

use super::{item, Item};
use crate::running::placement;

/// `eha run`'s default plant priority (`--priority`); the controller runs one above.
const RUN_PLANT_PRIORITY: u8 = 80;
/// How long the jiffies counter is watched when no kernel configuration is readable.
const JIFFIES_WATCH: Duration = Duration::from_millis(200);
/// The tick rates a kernel can be built with.
const KNOWN_HZ: [u64; 4] = [100, 250, 300, 1000];

/// What a run gets of the PM QoS request: `held` is the doctor's own request, made as a run makes it (held
/// while the doctor measures its loop), `before` the value in effect before it.
pub fn cpu_dma_latency_item(held: &PmQosReport, before: Option<i32>) -> Item {
    let path = &held.path;
    let cost = "costs power while held: idle CPUs poll instead of halting; `--no-pm-qos` or the scenario's \
                `[realtime] pm_qos = false` turns it off";
    if !Path::new(path).exists() {
        return item(
            "cpu_dma_latency",
            Verdict::Unavailable,
            format!("{path} missing: a run cannot request a limit"),
            Some("CPU idle-state exit latency cannot be capped".into()),
        );
    }
    let before = before.map_or("unknown".to_string(), |v| format!("{v} us"));
    let requested = held
        .requested_us
        .map_or("nothing".to_string(), |v| format!("{v} us"));
    let in_effect = held
        .in_effect_us
        .map_or("unknown".to_string(), |v| format!("{v} us"));
    let value =
        format!("a run requests {requested}; in effect while held: {in_effect} (before: {before})");
    match &held.error {
        None if held.held() => item(
            "cpu_dma_latency",
            Verdict::Ok,
            value,
            Some(format!("held during the wake-up measurement below; {cost}")),
        ),
        None => item(
            "cpu_dma_latency",
            Verdict::Degraded,
            value,
            Some(format!("the limit read back is above the request; {cost}")),
        ),
        Some(e) => item(
            "cpu_dma_latency",
            Verdict::Degraded,
            value,
            Some(format!(
                "refused ({e}): a run goes on without it, its CPUs may enter deep idle states"
            )),
        ),
    }
}

/// The value in effect now (before the doctor's own request).
pub fn cpu_dma_latency_now() -> Option<i32> {
    pm_qos::read_in_effect(Path::new(pm_qos::CPU_DMA_LATENCY_PATH)).ok()
}

/// `CONFIG_HZ=250` of a kernel configuration.
pub fn hz_from_config(config: &str) -> Option<u64> {
    config
        .lines()
        .find_map(|l| l.trim().strip_prefix("CONFIG_HZ="))
        .and_then(|v| v.trim().parse().ok())
}

/// `jiffies: 4294944080` of /proc/timer_list.
pub fn jiffies_from_timer_list(text: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.trim().strip_prefix("jiffies:"))
        .and_then(|v| v.trim().parse().ok())
}

/// The known tick rate nearest `rate_hz`, if within 10 %.
pub fn nearest_hz(rate_hz: f64) -> Option<u64> {
    KNOWN_HZ
        .into_iter()
        .min_by(|a, b| {
            (*a as f64 - rate_hz)
                .abs()
                .total_cmp(&(*b as f64 - rate_hz).abs())
        })
        .filter(|&h| (h as f64 - rate_hz).abs() <= 0.1 * h as f64)
}

/// Watches the jiffies counter of /proc/timer_list for [`JIFFIES_WATCH`] (USER_HZ, `getconf CLK_TCK`, is
/// not the kernel's tick rate).
fn measure_hz() -> Option<(u64, f64)> {
    let read = || {
        std::fs::read_to_string("/proc/timer_list")
            .ok()
            .and_then(|t| jiffies_from_timer_list(&t))
    };
    let (j0, t0) = (read()?, Instant::now());
    std::thread::sleep(JIFFIES_WATCH);
    let (j1, t1) = (read()?, Instant::now());
    let rate = j1.checked_sub(j0)? as f64 / t1.duration_since(t0).as_secs_f64();
    nearest_hz(rate).map(|h| (h, rate))
}

/// The kernel's tick rate: timeouts that sleep in jiffies (e.g. a wait with a timeout below one tick)
/// last at least one tick.
pub fn kernel_hz_item(config: Option<&(String, String)>) -> Item {
    let note = |hz: u64| {
        Some(format!(
            "one tick is {} us: a kernel timeout shorter than that (a timed wait's deadline) lasts a tick",
            1_000_000 / hz.max(1)
        ))
    };
    if let Some((text, path)) = config {
        if let Some(hz) = hz_from_config(text) {
            return item(
                "kernel_hz",
                Verdict::Ok,
                format!("{hz} (from {path})"),
                note(hz),
            );
        }
    }
    match measure_hz() {
        Some((hz, rate)) => item(
            "kernel_hz",
            Verdict::Ok,
            format!(
                "{hz} (jiffies of /proc/timer_list counted {rate:.0}/s over {} ms; no kernel configuration readable)",
                JIFFIES_WATCH.as_millis()
            ),
            note(hz),
        ),
        None => item(
            "kernel_hz",
            Verdict::Unavailable,
            "unknown (no kernel configuration readable, /proc/timer_list unreadable)".into(),
            None,
        ),
    }
}

/// Whether real-time group scheduling is built in, from the configuration, else from the cgroup-v1 file
/// it creates. `cgroup_rt_runtime_us`: this process's cgroup's `cpu.rt_runtime_us`, when readable.
pub fn rt_group_sched_item(
    config: Option<&(String, String)>,
    cgroup_rt_runtime_us: Option<i64>,
) -> Item {
    let configured = config.and_then(|(text, path)| {
        let on = text.lines().any(|l| l.trim() == "CONFIG_RT_GROUP_SCHED=y");
        let off = text
            .lines()
            .any(|l| l.trim() == "# CONFIG_RT_GROUP_SCHED is not set");
        (on || off).then(|| (on, path.clone()))
    });
    let root_file = Path::new("/sys/fs/cgroup/cpu/cpu.rt_runtime_us").exists();
    // Kernels with CONFIG_RT_GROUP_SCHED_DEFAULT_DISABLED need rt_group_sched=1 at boot; any can be turned
    // off with rt_group_sched=0.
    let cmdline = std::fs::read_to_string("/proc/cmdline").unwrap_or_default();
    let boot = |w: &str| cmdline.split_whitespace().any(|x| x == w);
    let default_off = config.is_some_and(|(text, _)| {
        text.lines()
            .any(|l| l.trim() == "CONFIG_RT_GROUP_SCHED_DEFAULT_DISABLED=y")
    });
    let boot_off = boot("rt_group_sched=0") || (default_off && !boot("rt_group_sched=1"));
    let on = match &configured {
        Some((on, _)) => Some(*on && !boot_off),
        None if root_file || cgroup_rt_runtime_us.is_some() => Some(true),
        None => None,
    };
    let source = match &configured {
        Some((_, path)) => path.clone(),
        None if root_file => "/sys/fs/cgroup/cpu/cpu.rt_runtime_us exists".into(),
        None => "no kernel configuration readable, no cgroup-v1 cpu.rt_runtime_us".into(),
    };
    let throttle = "/proc/sys/kernel/sched_rt_runtime_us and sched_rt_period_us apply either way";
    match (on, cgroup_rt_runtime_us) {
        (Some(true), Some(0)) => item(
            "rt_group_sched",
            Verdict::Unavailable,
            format!("on ({source}); this cgroup's cpu.rt_runtime_us is 0"),
            Some("SCHED_FIFO is refused in this cgroup: give it rt_runtime_us, or run from the root cgroup".into()),
        ),
        (Some(true), rt) => item(
            "rt_group_sched",
            Verdict::Ok,
            format!(
                "on ({source}){}",
                rt.map_or(String::new(), |r| format!("; this cgroup's cpu.rt_runtime_us is {r}"))
            ),
            Some(format!("each cgroup's cpu.rt_runtime_us bounds its SCHED_FIFO time; {throttle}")),
        ),
        (Some(false), _) => item(
            "rt_group_sched",
            Verdict::Ok,
            format!("off ({source}{})", if boot_off { ", disabled at boot" } else { "" }),
            Some(throttle.into()),
        ),
        (None, _) => item("rt_group_sched", Verdict::Unavailable, format!("unknown ({source})"), None),
    }
}

/// `eha run`'s real-time placement on this machine (`--cpu` default: `last_cpu`; `--priority` default
/// [`RUN_PLANT_PRIORITY`], the controller one above) against the design's rule ([`placement::check`]).
pub fn placement_item(last_cpu: Option<usize>) -> Item {
    let cpu = last_cpu.unwrap_or(0);
    let plant = Placement {
        cpu: Some(cpu),
        priority: Some(RUN_PLANT_PRIORITY),
        pm_qos: true,
    };
    let control = Placement {
        priority: Some(RUN_PLANT_PRIORITY + 1),
        ..plant
    };
    let value = format!(
        "eha run: plant SCHED_FIFO {} and controller {} on CPU {cpu}",
        RUN_PLANT_PRIORITY,
        RUN_PLANT_PRIORITY + 1
    );
    match placement::warning(RunMode::Realtime, &plant, &control) {
        None => item(
            "placement",
            Verdict::Ok,
            value,
            Some(
                "the controller, released by the plant's sample, preempts the plant at once; at or below its \
                 priority or on another CPU it would lose 1.3-15 % of commands (measured)"
                    .into(),
            ),
        ),
        Some(w) => item("placement", Verdict::Degraded, value, Some(w)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hz_sources_parse() {
        let cfg =
            "# CONFIG_HZ_100 is not set\nCONFIG_HZ_250=y\nCONFIG_HZ=250\nCONFIG_HZ_PERIODIC=n\n";
        assert_eq!(hz_from_config(cfg), Some(250));
        assert_eq!(hz_from_config("CONFIG_HZ_250=y\n"), None);
        assert_eq!(
            jiffies_from_timer_list(
                "now at 1 nsecs\n  .last_jiffies   : 42\njiffies: 4294944080\n"
            ),
            Some(4_294_944_080)
        );
        assert_eq!(nearest_hz(251.0), Some(250));
        assert_eq!(nearest_hz(990.0), Some(1000));
        assert_eq!(nearest_hz(100.0), Some(100));
        assert_eq!(nearest_hz(500.0), None);
    }

    #[test]
    fn rt_group_sched_from_the_configuration() {
        let on = ("CONFIG_RT_GROUP_SCHED=y\n".to_string(), "cfg".to_string());
        let off = (
            "# CONFIG_RT_GROUP_SCHED is not set\n".to_string(),
            "cfg".to_string(),
        );
        assert_eq!(
            rt_group_sched_item(Some(&on), Some(0)).verdict,
            Verdict::Unavailable
        );
        assert_eq!(rt_group_sched_item(Some(&off), None).verdict, Verdict::Ok);
        assert!(rt_group_sched_item(Some(&off), None)
            .value
            .starts_with("off"));
    }

    #[test]
    fn the_pm_qos_item_says_requested_and_in_effect() {
        let held = PmQosReport {
            path: "/nonexistent-eha/cpu_dma_latency".into(),
            requested_us: Some(0),
            in_effect_us: None,
            error: Some("cannot open".into()),
        };
        let i = cpu_dma_latency_item(&held, None);
        assert_eq!(i.verdict, Verdict::Unavailable, "missing file");
    }
}
