//! `eha clean`: removes what killed runs left behind (iceoryx2 resources of dead nodes, record rings whose
//! supervisor is gone). Every start of `eha run` does the same; live runs are never touched.

use rt_core::ipc::{cleanup_stale, list_eha_services};
use rt_core::shm_ring::{remove_stale, ring_dir};

use crate::error::{CliError, CliResult, EXIT_OK};

/// Arguments of `eha clean`.
#[derive(Debug, clap::Args)]
pub struct CleanArgs {
    /// Print what was done as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `eha clean`.
pub fn run(args: &CleanArgs) -> CliResult {
    let nodes = cleanup_stale().map_err(|e| CliError::infra(e.to_string()))?;
    let rings = remove_stale(&ring_dir()).map_err(|e| CliError::infra(e.to_string()))?;
    let services = list_eha_services().unwrap_or_default();
    if args.json {
        let v = serde_json::json!({
            "dead_nodes_removed": nodes.removed + nodes.removed_by_other,
            "dead_nodes_failed": nodes.failed,
            "live_nodes": nodes.alive,
            "rings_removed": rings.removed.len(),
            "rings_live": rings.live.len(),
            "services_remaining": services,
        });
        println!("{v}");
    } else {
        println!(
            "removed {} dead nodes ({} could not be removed), {} stale record rings; {} live nodes and {} live rings left alone; {} eha services remain",
            nodes.removed + nodes.removed_by_other,
            nodes.failed,
            rings.removed.len(),
            nodes.alive,
            rings.live.len(),
            services.len()
        );
    }
    Ok(EXIT_OK)
}
