//! The machine a run, a bench or a doctor's check ran on, as reports, bench headers and `eha doctor` describe
//! it: host, CPU model, kernel and its preemption model, CPUs (online, allowed, isolated, nohz_full),
//! clocksource, real-time throttling. Read from /proc, /sys and uname(2); reading never fails (what cannot be
//! read is `None` or empty).

use std::path::Path;

use rt_core::os;
use serde::Serialize;

/// What benches and reports say about the machine they ran on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MachineInfo {
    pub hostname: String,
    /// `model name` of /proc/cpuinfo.
    pub cpu_model: Option<String>,
    /// `uname -r`.
    pub kernel: String,
    /// `uname -v`.
    pub kernel_version: String,
    /// `uname -m`.
    pub arch: String,
    pub preemption: Preemption,
    pub cpus_online: Vec<usize>,
    /// The process's allowed CPUs (its main thread's affinity).
    pub cpus_allowed: Vec<usize>,
    /// /sys/devices/system/cpu/isolated (isolcpus=).
    pub cpus_isolated: Vec<usize>,
    /// /sys/devices/system/cpu/nohz_full; `None` when the kernel has no NO_HZ_FULL.
    pub cpus_nohz_full: Option<Vec<usize>>,
    pub clocksource: Option<String>,
    pub clocksources_available: Vec<String>,
    /// /proc/sys/kernel/sched_rt_runtime_us (-1: no throttling).
    pub rt_runtime_us: Option<i64>,
    /// /proc/sys/kernel/sched_rt_period_us.
    pub rt_period_us: Option<i64>,
}

/// The kernel's preemption model and where it was read.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Preemption {
    /// `rt`, `full`, `lazy`, `voluntary`, `none` or `unknown`.
    pub model: String,
    /// Built with PREEMPT_DYNAMIC (the model is chosen at boot, `preempt=`).
    pub dynamic: bool,
    /// Where the model was read.
    pub source: String,
}

/// Describes the machine: kernel, preemption model, CPUs (online, allowed, isolated, nohz_full), clocksource,
/// real-time throttling, host name and CPU model. Reads only; never fails (what cannot be read is `None`
/// or empty).
pub fn machine_description() -> MachineInfo {
    let uts = uname();
    let hostname = uts
        .as_ref()
        .map(|u| u.nodename.clone())
        .or_else(|| read_trimmed("/proc/sys/kernel/hostname"))
        .unwrap_or_default();
    let (kernel, kernel_version, arch) = uts
        .map(|u| (u.release, u.version, u.machine))
        .unwrap_or_default();
    let cpu_list = |path: &str| read_trimmed(path).and_then(|t| os::parse_cpu_list(&t).ok());
    MachineInfo {
        hostname,
        cpu_model: read_trimmed("/proc/cpuinfo").and_then(|t| cpu_model(&t)),
        preemption: detect_preemption(&kernel, &kernel_version),
        kernel,
        kernel_version,
        arch,
        cpus_online: os::online_cpus().unwrap_or_default(),
        cpus_allowed: os::process_allowed_cpus().unwrap_or_default(),
        cpus_isolated: cpu_list("/sys/devices/system/cpu/isolated").unwrap_or_default(),
        cpus_nohz_full: cpu_list("/sys/devices/system/cpu/nohz_full"),
        clocksource: read_trimmed(
            "/sys/devices/system/clocksource/clocksource0/current_clocksource",
        ),
        clocksources_available: read_trimmed(
            "/sys/devices/system/clocksource/clocksource0/available_clocksource",
        )
        .map(|t| t.split_whitespace().map(str::to_string).collect())
        .unwrap_or_default(),
        rt_runtime_us: read_trimmed("/proc/sys/kernel/sched_rt_runtime_us")
            .and_then(|t| t.parse().ok()),
        rt_period_us: read_trimmed("/proc/sys/kernel/sched_rt_period_us")
            .and_then(|t| t.parse().ok()),
    }
}

/// The machine in one line, for the headers of benches: host, CPU model, kernel, preemption model, CPUs
/// (online, allowed, isolated), clocksource, real-time throttling.
pub fn machine_line(m: &MachineInfo) -> String {
    let list = |v: &[usize]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            os::format_cpu_list(v)
        }
    };
    let throttle = match (m.rt_runtime_us, m.rt_period_us) {
        (Some(-1), _) => "off".to_string(),
        (Some(r), Some(p)) => format!("{r}/{p} us"),
        _ => "unknown".to_string(),
    };
    format!(
        "{} ({}), {} {}, preemption {}{}, CPUs online {} allowed {} isolated {}, clocksource {}, RT throttle {}",
        m.hostname,
        m.cpu_model.as_deref().unwrap_or("unknown CPU"),
        m.kernel,
        m.arch,
        m.preemption.model,
        if m.preemption.dynamic { " (dynamic)" } else { "" },
        list(&m.cpus_online),
        list(&m.cpus_allowed),
        list(&m.cpus_isolated),
        m.clocksource.as_deref().unwrap_or("unknown"),
        throttle
    )
}

/// A file's text without surrounding whitespace, `None` when it cannot be read.
pub(crate) fn read_trimmed(path: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

struct Uname {
    nodename: String,
    release: String,
    version: String,
    machine: String,
}

fn uname() -> Option<Uname> {
    // SAFETY: utsname is plain data; uname fills it with NUL-terminated strings.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    // SAFETY: the pointer is valid.
    if unsafe { libc::uname(&mut u) } != 0 {
        return None;
    }
    let field = |f: &[libc::c_char]| {
        let bytes: Vec<u8> = f
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    };
    Some(Uname {
        nodename: field(&u.nodename),
        release: field(&u.release),
        version: field(&u.version),
        machine: field(&u.machine),
    })
}

fn cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        (k.trim() == "model name").then(|| v.trim().to_string())
    })
}

/// The current model in /sys/kernel/debug/sched/preempt: `none voluntary (full) lazy` -> `full`.
fn preempt_from_debugfs(text: &str) -> Option<String> {
    text.split_whitespace()
        .find(|w| w.starts_with('(') && w.ends_with(')'))
        .map(|w| w.trim_matches(|c| c == '(' || c == ')').to_string())
}

/// `preempt=full` on the kernel command line.
fn preempt_from_cmdline(cmdline: &str) -> Option<String> {
    cmdline
        .split_whitespace()
        .take_while(|w| *w != "--")
        .find_map(|w| w.strip_prefix("preempt="))
        .map(str::to_string)
}

/// The model the kernel configuration selects (for PREEMPT_DYNAMIC: the boot default).
fn preempt_from_config(config: &str) -> Option<String> {
    let set = |name: &str| config.lines().any(|l| l.trim() == format!("{name}=y"));
    if set("CONFIG_PREEMPT_RT") {
        Some("rt".into())
    } else if set("CONFIG_PREEMPT_LAZY") {
        Some("lazy".into())
    } else if set("CONFIG_PREEMPT") {
        Some("full".into())
    } else if set("CONFIG_PREEMPT_VOLUNTARY") {
        Some("voluntary".into())
    } else if set("CONFIG_PREEMPT_NONE") {
        Some("none".into())
    } else {
        None
    }
}

/// The kernel's configuration: /boot/config-RELEASE, or /proc/config.gz through `gzip -dc` (no gzip
/// decoder in this program; without gzip this source is skipped).
pub(crate) fn kernel_config(release: &str) -> Option<(String, String)> {
    let boot = format!("/boot/config-{release}");
    if let Ok(text) = std::fs::read_to_string(&boot) {
        return Some((text, boot));
    }
    let out = std::process::Command::new("gzip")
        .args(["-dc", "/proc/config.gz"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    out.status.success().then(|| {
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            "/proc/config.gz".to_string(),
        )
    })
}

/// Tokens of `uname -v` that name the build's preemption: `PREEMPT_RT`, `PREEMPT_DYNAMIC`, ...
fn uname_preempt_tokens(version: &str) -> Vec<&str> {
    version
        .split_whitespace()
        .filter(|w| *w == "PREEMPT" || w.starts_with("PREEMPT_"))
        .collect()
}

/// Reads the preemption model from, in order: /sys/kernel/realtime, `uname -v`, and for PREEMPT_DYNAMIC
/// builds the current model in /sys/kernel/debug/sched/preempt (root, debugfs mounted), `preempt=` on the
/// kernel command line, or the configured boot default.
fn detect_preemption(release: &str, version: &str) -> Preemption {
    let tokens = uname_preempt_tokens(version);
    let dynamic = tokens.contains(&"PREEMPT_DYNAMIC");
    let found = |model: &str, source: String| Preemption {
        model: model.to_string(),
        dynamic,
        source,
    };
    if read_trimmed("/sys/kernel/realtime").as_deref() == Some("1") {
        return found("rt", "/sys/kernel/realtime is 1".into());
    }
    if tokens.contains(&"PREEMPT_RT") {
        return found("rt", "uname -v says PREEMPT_RT".into());
    }
    if dynamic {
        if let Some(m) =
            read_trimmed("/sys/kernel/debug/sched/preempt").and_then(|t| preempt_from_debugfs(&t))
        {
            return found(&m, "/sys/kernel/debug/sched/preempt".into());
        }
        if let Some(m) = read_trimmed("/proc/cmdline").and_then(|t| preempt_from_cmdline(&t)) {
            return found(&m, "preempt= on the kernel command line".into());
        }
        if let Some((cfg, path)) = kernel_config(release) {
            if let Some(m) = preempt_from_config(&cfg) {
                return found(
                    &m,
                    format!("boot default in {path}, no preempt= on the command line"),
                );
            }
        }
        return found(
            "unknown",
            "PREEMPT_DYNAMIC, current model not readable".into(),
        );
    }
    if tokens.contains(&"PREEMPT_LAZY") {
        return found("lazy", "uname -v says PREEMPT_LAZY".into());
    }
    if tokens.contains(&"PREEMPT") {
        return found("full", "uname -v says PREEMPT".into());
    }
    match kernel_config(release)
        .and_then(|(cfg, path)| preempt_from_config(&cfg).map(|m| (m, path)))
    {
        Some((m, path)) => found(&m, path),
        None => found("unknown", "uname -v names no preemption model".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preemption_sources_parse() {
        assert_eq!(
            preempt_from_debugfs("none voluntary (full) lazy").as_deref(),
            Some("full")
        );
        assert_eq!(
            preempt_from_debugfs("(none) voluntary full").as_deref(),
            Some("none")
        );
        assert_eq!(preempt_from_debugfs("none voluntary full"), None);
        assert_eq!(
            preempt_from_cmdline("quiet preempt=voluntary root=/dev/vda").as_deref(),
            Some("voluntary")
        );
        assert_eq!(preempt_from_cmdline("quiet -- preempt=full"), None);
        let cfg = "CONFIG_PREEMPT_NONE=y\n# CONFIG_PREEMPT is not set\nCONFIG_PREEMPT_DYNAMIC=y\n";
        assert_eq!(preempt_from_config(cfg).as_deref(), Some("none"));
        assert_eq!(
            preempt_from_config("CONFIG_PREEMPT=y\nCONFIG_PREEMPT_RT=y\n").as_deref(),
            Some("rt")
        );
        assert_eq!(
            preempt_from_config("CONFIG_PREEMPT=y\n").as_deref(),
            Some("full")
        );
        assert_eq!(preempt_from_config("CONFIG_HZ=250\n"), None);
        assert_eq!(
            uname_preempt_tokens("#1 SMP PREEMPT_DYNAMIC @0"),
            vec!["PREEMPT_DYNAMIC"]
        );
        assert_eq!(
            uname_preempt_tokens("#1 SMP PREEMPT_RT Tue Jan 1"),
            vec!["PREEMPT_RT"]
        );
        assert!(uname_preempt_tokens("#1 SMP Debian").is_empty());
    }

    #[test]
    fn machine_description_matches_the_kernel_files() {
        let m = machine_description();
        let online = std::fs::read_to_string("/sys/devices/system/cpu/online").unwrap();
        assert_eq!(m.cpus_online, os::parse_cpu_list(&online).unwrap());
        assert!(!m.kernel.is_empty());
        let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap();
        assert_eq!(m.kernel, release.trim());
        let json = serde_json::to_value(&m).unwrap();
        for key in [
            "kernel",
            "preemption",
            "cpus_online",
            "cpus_isolated",
            "clocksource",
            "rt_runtime_us",
            "hostname",
            "cpu_model",
        ] {
            assert!(json.get(key).is_some(), "{key} missing in {json}");
        }
    }
}
