//! Tests of the controller's decision table against the fault catalogue and the documents: every plant
//! fault kind is detected by some monitor or listed as not monitored (with why), every name in the table
//! is a catalogue kind, and docs/FAULTS.md shows the table as `control_proc::monitors` renders it.

use control_proc::monitors::{monitor_table_markdown, MONITOR_TABLE, NOT_MONITORED};
use plant_proc::faults::PlantFault;

use super::scenarios::fault_kinds;

const BEGIN: &str =
    "<!-- monitor-table:begin (rendered from control-proc/src/monitors.rs MONITOR_TABLE) -->";
const END: &str = "<!-- monitor-table:end -->";

#[test]
fn every_plant_fault_kind_is_covered_or_declared_not_monitored() {
    let covered: Vec<&str> = MONITOR_TABLE
        .iter()
        .flat_map(|m| m.covers.iter().copied())
        .collect();
    for f in PlantFault::ALL {
        let name = f.name();
        let c = covered.contains(&name);
        let n = NOT_MONITORED.iter().any(|(k, _)| *k == name);
        assert!(
            c || n,
            "{name}: in no monitor's `covers` and not in NOT_MONITORED"
        );
        assert!(!(c && n), "{name}: both covered and declared not monitored");
    }
    let kinds = fault_kinds();
    for name in covered.iter().chain(NOT_MONITORED.iter().map(|(k, _)| k)) {
        assert!(
            kinds.contains(name),
            "{name}: not a fault kind of the catalogue"
        );
    }
}

#[test]
fn faults_md_shows_the_monitor_table() {
    let doc = include_str!("../../../docs/FAULTS.md");
    let start = doc
        .find(BEGIN)
        .expect("docs/FAULTS.md: the monitor table's begin marker")
        + BEGIN.len();
    let end = doc[start..]
        .find(END)
        .expect("docs/FAULTS.md: the end marker")
        + start;
    assert_eq!(
        doc[start..end].trim(),
        monitor_table_markdown().trim(),
        "docs/FAULTS.md's monitor table differs from MONITOR_TABLE: paste monitor_table_markdown()"
    );
}
