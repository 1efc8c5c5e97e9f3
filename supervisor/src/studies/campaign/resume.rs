//! `eha campaign run --resume --out DIR`: a run (a shard, typically) started again into its own directory,
//! as a batch scheduler does when it requeues a task. The directory must hold the same campaign and shard
//! (`shard.json`: hash, shard, entries, parameter columns), or be new or empty; the entries it already
//! finished are kept and only the others run.
//!
//! What an entry finished is read from `results.csv` when an earlier attempt got that far, and from the
//! journal, `rows.partial.csv`: every run appends each entry's row to it as the entry finishes (one flushed
//! line) and removes it once `results.csv` holds every row, so an attempt killed at any point loses only
//! the entries that were running. `error` rows are not
//! kept: an entry that could not run is tried again. A kept run directory of an entry that had not finished
//! (`entries/NNNNNN`) is moved to `entries/NNNNNN.interrupted` so the entry can run again into its own name.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::results::{read_appended, read_csv, read_shard, ShardInfo};
use super::run::{entry_dir_name, Row};
use crate::error::CliError;

/// The journal's file name in a campaign directory.
pub const JOURNAL: &str = "rows.partial.csv";

/// What an earlier attempt left in the directory.
#[derive(Debug, Default)]
pub struct Earlier {
    /// The rows of the entries it finished (not `error`), by entry id.
    pub done: BTreeMap<usize, Row>,
}

/// Opens `out` for a resumed run of `info`: creates it when it does not exist; otherwise checks it is the
/// same campaign and shard (else a one-line error, exit 2, nothing touched) and reads what it finished.
pub fn open(out: &Path, info: &ShardInfo) -> Result<Earlier, CliError> {
    let od = out.display();
    if !out.exists() {
        std::fs::create_dir_all(out)
            .map_err(|e| CliError::infra(format!("--out {od}: cannot create: {e}")))?;
        return Ok(Earlier::default());
    }
    if !out.join("shard.json").exists() {
        let empty = std::fs::read_dir(out)
            .map_err(|e| CliError::invalid(format!("--out {od}: cannot read: {e}")))?
            .next()
            .is_none();
        if empty {
            return Ok(Earlier::default());
        }
        return Err(CliError::invalid(format!(
            "--resume --out {od}: not a campaign directory (no shard.json) and not empty; give the shard's \
             own directory or a new one (nothing was written)"
        )));
    }
    let was = read_shard(out)?;
    let shard =
        |s: Option<[usize; 2]>| s.map_or("unsharded".to_string(), |[i, n]| format!("{i}/{n}"));
    if was.campaign_sha256 != info.campaign_sha256 {
        return Err(CliError::invalid(format!(
            "--resume --out {od}: holds campaign '{}' sha256 {}, not this campaign '{}' sha256 {} (same file, \
             mode and --rate needed; nothing was written)",
            was.campaign, was.campaign_sha256, info.campaign, info.campaign_sha256
        )));
    }
    if was.shard != info.shard
        || was.entry_ids != info.entry_ids
        || was.param_paths != info.param_paths
    {
        return Err(CliError::invalid(format!(
            "--resume --out {od}: holds shard {} of campaign '{}', not shard {} (resume a shard into its own \
             directory; nothing was written)",
            shard(was.shard),
            was.campaign,
            shard(info.shard)
        )));
    }
    let results = out.join("results.csv");
    let journal = out.join(JOURNAL);
    // results.csv first (an earlier attempt finished with some `error` rows), then the journal of any
    // attempt since (which appends what it ran after it).
    let mut rows = if results.exists() {
        read_csv(&results, &info.param_paths)?
    } else {
        Vec::new()
    };
    if journal.exists() {
        let text = std::fs::read_to_string(&journal)
            .map_err(|e| CliError::invalid(format!("{}: cannot read: {e}", journal.display())))?;
        rows.extend(read_appended(
            &text,
            &journal.display().to_string(),
            &info.param_paths,
        )?);
    }
    let mut done = BTreeMap::new();
    for r in rows {
        // The last row of an entry counts (an entry retried after an error appends a second one).
        if r.outcome == "error" {
            done.remove(&r.entry_id);
        } else if info.entry_ids.binary_search(&r.entry_id).is_ok() {
            done.insert(r.entry_id, r);
        }
    }
    Ok(Earlier { done })
}

/// Moves the kept run directory of every entry of `todo` out of the way (`entries/NNNNNN.interrupted`,
/// replacing an older one), so each runs again into its own name.
pub fn set_aside_unfinished(out: &Path, todo: &[usize]) -> Result<(), CliError> {
    for id in todo {
        let d: PathBuf = out.join(entry_dir_name(*id));
        if !d.exists() {
            continue;
        }
        let aside = out.join(format!("{}.interrupted", entry_dir_name(*id)));
        let io = |e: std::io::Error| CliError::infra(format!("{}: {e}", d.display()));
        if aside.exists() {
            std::fs::remove_dir_all(&aside).map_err(io)?;
        }
        std::fs::rename(&d, &aside).map_err(io)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::campaign::results::{write_csv, RowAppender};

    fn info(shard: Option<[usize; 2]>, ids: Vec<usize>) -> ShardInfo {
        ShardInfo::for_tests(4, shard, ids)
    }

    fn row(id: usize, outcome: &str) -> Row {
        Row {
            magnitude: Some(1.0),
            t_inject_s: Some(0.1),
            seed: 7,
            fault_tick: Some(1000),
            max_error_after_fault_deg: Some(0.1),
            max_chamber_pressure_bar: Some(50.0),
            final_surface_angle_deg: Some(8.0),
            trace_blake3: "ff".into(),
            wall_s: 0.25,
            ..Row::for_tests(id, "gust", outcome, "met")
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-resume-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_new_or_empty_directory_starts_afresh() {
        let d = tmp("new");
        let i = info(Some([1, 2]), vec![0, 2]);
        assert!(open(&d, &i).unwrap().done.is_empty(), "created");
        assert!(d.is_dir());
        assert!(open(&d, &i).unwrap().done.is_empty(), "empty");
        std::fs::write(d.join("x"), "y").unwrap();
        let e = open(&d, &i).unwrap_err().to_string();
        assert!(
            e.contains("not a campaign directory") && !e.contains('\n'),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn another_campaign_or_shard_is_refused() {
        let d = tmp("other");
        std::fs::create_dir_all(&d).unwrap();
        let mine = info(Some([1, 2]), vec![0, 2]);
        super::super::results::write_shard(&d.join("shard.json"), &mine).unwrap();
        let other = info(Some([2, 2]), vec![1, 3]);
        let e = open(&d, &other).unwrap_err().to_string();
        assert!(
            e.contains("holds shard 1/2") && e.contains("not shard 2/2"),
            "{e}"
        );
        let changed = ShardInfo {
            campaign_sha256: "def".into(),
            ..mine.clone()
        };
        let e = open(&d, &changed).unwrap_err().to_string();
        assert!(e.contains("sha256 abc") && e.contains("sha256 def"), "{e}");
        assert!(open(&d, &mine).unwrap().done.is_empty());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_journal_keeps_finished_entries_and_drops_a_cut_line_and_errors() {
        let d = tmp("journal");
        std::fs::create_dir_all(&d).unwrap();
        let i = info(None, vec![0, 1, 2, 3]);
        super::super::results::write_shard(&d.join("shard.json"), &i).unwrap();
        let j = d.join(JOURNAL);
        {
            let mut a = RowAppender::open(&j, &i.param_paths).unwrap();
            a.append(&row(2, "tolerated")).unwrap();
            a.append(&row(0, "error")).unwrap();
            a.append(&row(3, "error")).unwrap();
        }
        {
            // Reopened by a second attempt: no second header; entry 3 now ran.
            let mut a = RowAppender::open(&j, &i.param_paths).unwrap();
            a.append(&row(3, "detected")).unwrap();
        }
        // A third attempt was killed in the middle of writing entry 1's row.
        let mut text = std::fs::read_to_string(&j).unwrap();
        assert_eq!(text.matches("entry_id").count(), 1, "one header");
        text.push_str("1,gust,1,0.1");
        std::fs::write(&j, &text).unwrap();
        let done = open(&d, &i).unwrap().done;
        assert_eq!(done.keys().copied().collect::<Vec<_>>(), [2, 3]);
        assert_eq!(done[&2], row(2, "tolerated"), "read back exactly");
        assert_eq!(
            done[&3].outcome, "detected",
            "the last row of an entry counts"
        );
        // results.csv of an earlier attempt comes first, the journal of the attempt since then after it.
        std::fs::remove_file(&j).unwrap();
        RowAppender::open(&j, &i.param_paths)
            .unwrap()
            .append(&row(2, "tolerated"))
            .unwrap();
        write_csv(
            &d.join("results.csv"),
            &i.param_paths,
            &[row(0, "missed"), row(2, "error")],
        )
        .unwrap();
        let done = open(&d, &i).unwrap().done;
        assert_eq!(done.keys().copied().collect::<Vec<_>>(), [0, 2]);
        assert_eq!(done[&2].outcome, "tolerated");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn unfinished_entry_directories_are_set_aside() {
        let d = tmp("aside");
        std::fs::create_dir_all(d.join("entries/000001")).unwrap();
        std::fs::create_dir_all(d.join("entries/000001.interrupted")).unwrap();
        std::fs::write(d.join("entries/000001/report.json"), "{}").unwrap();
        set_aside_unfinished(&d, &[0, 1]).unwrap();
        assert!(!d.join("entries/000001").exists());
        assert!(d.join("entries/000001.interrupted/report.json").exists());
        let _ = std::fs::remove_dir_all(&d);
    }
}
