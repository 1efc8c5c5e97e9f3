//! `eha campaign merge DIR...`: shard directories of one campaign (same campaign hash, disjoint entries
//! that together cover every entry) into the result the unsharded run writes: the same rows sorted by
//! entry id, read back exactly from each shard's `results.csv` (wall-clock fields aside, byte-identical).

use std::collections::BTreeSet;
use std::path::PathBuf;

use super::results::{read_csv, read_shard, ShardInfo};
use crate::error::{CliError, CliResult};
use crate::outputs::run_dir::create_run_dir;

/// Arguments of `eha campaign merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Shard directories written by `eha campaign run --shard I/N`.
    #[arg(required = true, num_args = 1..)]
    pub dirs: Vec<PathBuf>,
    /// Output directory (must not exist). Default: runs/<UTC time>-campaign-<name>-merged.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub fail_on: super::FailOnArgs,
    /// Print the account as one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub junit: crate::outputs::junit::JunitArg,
}

/// `eha campaign merge`.
pub fn run(a: &MergeArgs) -> CliResult {
    let fail_on = a.fail_on.parse()?;
    let junit = a.junit.claim(a.out.as_deref())?;
    let mut infos: Vec<ShardInfo> = Vec::new();
    for d in &a.dirs {
        infos.push(read_shard(d)?);
    }
    let first = infos[0].clone();
    for (k, (d, info)) in a.dirs.iter().zip(&infos).enumerate() {
        let Some([i, n]) = info.shard else { continue };
        if let Some(j) = infos[..k].iter().position(|o| o.shard == info.shard) {
            return Err(CliError::invalid(format!(
                "{} and {} are both shard {i}/{n}: give each shard once (a shard run again belongs in its \
                 own directory: `eha campaign run --resume --out DIR`)",
                a.dirs[j].display(),
                d.display()
            )));
        }
    }
    let mut seen: BTreeSet<usize> = BTreeSet::new();
    let mut rows = Vec::new();
    for (d, info) in a.dirs.iter().zip(&infos) {
        let dd = d.display();
        if info.campaign_sha256 != first.campaign_sha256 || info.param_paths != first.param_paths {
            return Err(CliError::invalid(format!(
                "{dd}: campaign '{}' sha256 {} is not the campaign of {} ('{}' sha256 {}): only shards of \
                 one campaign merge",
                info.campaign,
                info.campaign_sha256,
                a.dirs[0].display(),
                first.campaign,
                first.campaign_sha256
            )));
        }
        for id in &info.entry_ids {
            if !seen.insert(*id) {
                return Err(CliError::invalid(format!(
                    "{dd}: entry {id} is also in another directory given (shards must be disjoint)"
                )));
            }
        }
        let r = read_csv(&d.join("results.csv"), &info.param_paths)?;
        let ids: Vec<usize> = r.iter().map(|x| x.entry_id).collect();
        if ids != info.entry_ids {
            return Err(CliError::invalid(format!(
                "{dd}: results.csv has {} rows for the {} entries of shard.json (an interrupted shard? run it again)",
                ids.len(),
                info.entry_ids.len()
            )));
        }
        rows.extend(r);
    }
    let missing: Vec<usize> = (0..first.entries_total)
        .filter(|i| !seen.contains(i))
        .collect();
    if !missing.is_empty() {
        if let Some(text) = missing_shards(&infos) {
            return Err(CliError::invalid(format!(
                "the directories given cover {} of {} entries: missing {text} (give every shard)",
                seen.len(),
                first.entries_total
            )));
        }
        let shown: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(CliError::invalid(format!(
            "the directories given cover {} of {} entries: missing {}{} (give every shard)",
            seen.len(),
            first.entries_total,
            shown.join(", "),
            if missing.len() > 10 { ", ..." } else { "" }
        )));
    }
    rows.sort_by_key(|r| r.entry_id);
    let dir = create_run_dir(
        a.out.as_deref(),
        &format!("campaign-{}-merged", first.campaign),
    )?;
    for f in ["campaign.toml", "base.toml"] {
        let from = a.dirs[0].join(f);
        std::fs::copy(&from, dir.join(f))
            .map_err(|e| CliError::invalid(format!("{}: {e}", from.display())))?;
    }
    let info = ShardInfo {
        shard: None,
        entry_ids: rows.iter().map(|r| r.entry_id).collect(),
        ..first
    };
    super::results::write_shard(&dir.join("shard.json"), &info)?;
    let wall: f64 = rows.iter().map(|r| r.wall_s).sum();
    super::finish(
        &dir,
        &info,
        &rows,
        wall,
        None,
        &fail_on,
        junit.as_ref(),
        a.json,
    )
}

/// When every directory is a shard `I/N` of one `N`: the shards not given, e.g. `shard 3/4` or `shards 2/4,
/// 4/4`.
fn missing_shards(infos: &[ShardInfo]) -> Option<String> {
    let n = infos.first()?.shard?[1];
    let mut given = BTreeSet::new();
    for info in infos {
        match info.shard {
            Some([i, m]) if m == n => given.insert(i),
            _ => return None,
        };
    }
    let absent: Vec<String> = (1..=n)
        .filter(|i| !given.contains(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    match absent.len() {
        0 => None,
        1 => Some(format!("shard {}", absent[0])),
        k if k <= 10 => Some(format!("shards {}", absent.join(", "))),
        k => Some(format!("{k} shards ({}, ...)", absent[..10].join(", "))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shard(i: usize, n: usize) -> ShardInfo {
        ShardInfo::for_tests(
            8,
            Some([i, n]),
            (0..8).filter(|id| id % n == i - 1).collect(),
        )
    }

    #[test]
    fn the_shards_not_given_are_named() {
        assert_eq!(
            missing_shards(&[shard(1, 4), shard(2, 4), shard(4, 4)]).as_deref(),
            Some("shard 3/4")
        );
        assert_eq!(
            missing_shards(&[shard(3, 4)]).as_deref(),
            Some("shards 1/4, 2/4, 4/4")
        );
        assert_eq!(missing_shards(&[shard(1, 2), shard(2, 2)]), None);
        // Shards of different counts (or an unsharded directory): the entries are named instead.
        assert_eq!(missing_shards(&[shard(1, 2), shard(1, 4)]), None);
        let whole = ShardInfo {
            shard: None,
            ..shard(1, 1)
        };
        assert_eq!(missing_shards(&[whole]), None);
    }
}
