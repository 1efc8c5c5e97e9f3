//! What came of each step of the real-time setup: requested vs in effect, with a verdict and the reason.

use serde::Serialize;
use std::fmt;

/// How far a step got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// In effect as requested (read back).
    Ok,
    /// Partly in effect (read back), e.g. a lower priority or fewer bytes than requested.
    Degraded,
    /// Not in effect: not permitted, not supported, or invalid.
    Unavailable,
}

impl Verdict {
    /// `ok`, `degraded` or `unavailable`, as in the JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Degraded => "degraded",
            Verdict::Unavailable => "unavailable",
        }
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One step of the setup: what was asked, what the OS reports is in effect, and why they differ.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RtStep {
    /// `sched_fifo`, `affinity`, `mlockall`, `stack_prefault`, `heap_prefault` or `timer_slack`.
    pub name: &'static str,
    pub requested: String,
    /// What the readback shows, never what was merely asked for.
    pub in_effect: String,
    pub verdict: Verdict,
    /// Why the step is degraded or unavailable (the errno and the limit that caused it), or a remark.
    pub note: Option<String>,
}

/// The outcome of [`apply_to_current_thread`]: one [`RtStep`] per requested step.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RtReport {
    pub steps: Vec<RtStep>,
}

impl RtReport {
    /// One line per step that is not fully in effect, ready to print to stderr.
    pub fn warnings(&self) -> impl Iterator<Item = String> + '_ {
        self.steps
            .iter()
            .filter(|s| s.verdict != Verdict::Ok)
            .map(|s| {
                let mut line = format!(
                    "warning: rt setup: {} {}: requested {}, in effect {}",
                    s.name, s.verdict, s.requested, s.in_effect
                );
                if let Some(n) = &s.note {
                    line.push_str(": ");
                    line.push_str(n);
                }
                line
            })
    }

    /// True when every requested step is in effect as requested (also when nothing was requested).
    pub fn fully_applied(&self) -> bool {
        self.steps.iter().all(|s| s.verdict == Verdict::Ok)
    }

    /// The step of that name, if it was requested.
    pub fn step(&self, name: &str) -> Option<&RtStep> {
        self.steps.iter().find(|s| s.name == name)
    }
}

/// One table line per step: `verdict name requested -> in effect (note)`.
impl fmt::Display for RtReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.steps.is_empty() {
            return writeln!(f, "rt setup: nothing requested");
        }
        for s in &self.steps {
            write!(
                f,
                "{:<11} {:<14} requested {} -> in effect {}",
                s.verdict.as_str(),
                s.name,
                s.requested,
                s.in_effect
            )?;
            if let Some(n) = &s.note {
                write!(f, " ({n})")?;
            }
            writeln!(f)?;
        }
        Ok(())
    }
}

/// The report on one line, for a process's start-up banner:
/// `rt setup: affinity ok [1]; sched_fifo ok [SCHED_FIFO 80]; timer_slack ok [1ns]`.
pub fn rt_report_line(report: &RtReport) -> String {
    if report.steps.is_empty() {
        return "rt setup: nothing requested".to_string();
    }
    let parts: Vec<String> = report
        .steps
        .iter()
        .map(|s| format!("{} {} [{}]", s.name, s.verdict, s.in_effect))
        .collect();
    format!("rt setup: {}", parts.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warnings_and_line_say_what_is_not_in_effect() {
        let report = RtReport {
            steps: vec![
                RtStep {
                    name: "sched_fifo",
                    requested: "SCHED_FIFO 80".into(),
                    in_effect: "SCHED_OTHER".into(),
                    verdict: Verdict::Unavailable,
                    note: Some("EPERM".into()),
                },
                RtStep {
                    name: "timer_slack",
                    requested: "1ns".into(),
                    in_effect: "1ns".into(),
                    verdict: Verdict::Ok,
                    note: None,
                },
            ],
        };
        let w: Vec<String> = report.warnings().collect();
        assert_eq!(
            w,
            vec!["warning: rt setup: sched_fifo unavailable: requested SCHED_FIFO 80, in effect SCHED_OTHER: EPERM"]
        );
        assert!(!report.fully_applied());
        assert_eq!(
            rt_report_line(&report),
            "rt setup: sched_fifo unavailable [SCHED_OTHER]; timer_slack ok [1ns]"
        );
    }
}
