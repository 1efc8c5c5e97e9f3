//! `eha doctor`'s text output: one verdict line per item, the recommendations with their reasons, and the
//! summary line.

use rt_core::os::Verdict;

use super::DoctorReport;

pub(super) fn render_text(report: &DoctorReport) -> String {
    let mut out = String::new();
    for i in &report.items {
        out.push_str(&format!(
            "{:<11} {:<16} {}",
            i.verdict.as_str(),
            i.name,
            i.value
        ));
        if let Some(n) = &i.note {
            out.push_str(&format!(" -- {n}"));
        }
        out.push('\n');
    }
    for r in &report.recommendations {
        out.push_str(&format!(
            "recommend   {} = {} (default {}): {}, from the {}\n            why: {}\n",
            r.name, r.value, r.default, r.formula, r.measured, r.reason
        ));
    }
    out.push_str(&summary_line(report));
    out.push('\n');
    out
}

fn summary_line(report: &DoctorReport) -> String {
    let t = report.summary;
    let names = |v: Verdict| {
        report
            .items
            .iter()
            .filter(|i| i.verdict == v)
            .map(|i| i.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut line = format!(
        "summary: {} ok, {} degraded, {} unavailable",
        t.ok, t.degraded, t.unavailable
    );
    if t.degraded > 0 {
        line.push_str(&format!("; degraded: {}", names(Verdict::Degraded)));
    }
    if t.unavailable > 0 {
        line.push_str(&format!("; unavailable: {}", names(Verdict::Unavailable)));
    }
    let fifo_ok = report
        .items
        .iter()
        .any(|i| i.name == "sched_fifo" && i.verdict == Verdict::Ok);
    line.push_str(if fifo_ok {
        "; real-time runs here get SCHED_FIFO"
    } else {
        "; real-time runs here get no SCHED_FIFO (run as root or grant CAP_SYS_NICE / RLIMIT_RTPRIO)"
    });
    line
}
