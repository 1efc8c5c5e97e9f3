//! `eha`: the EHA emulator's command-line tool and supervisor.

use supervisor::{error, running, studies, tools};

use clap::{CommandFactory, Parser, Subcommand};

/// `eha --version`: the package version and the git revision it was built from.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (git ",
    env!("EHA_REVISION"),
    ")"
);

/// Real-time emulator of an electro-hydrostatic actuator (EHA) test bench: plant and controller processes on
/// hard-periodic loops over zero-copy iceoryx2 channels, under a supervisor with a latched safety interlock.
#[derive(Debug, Parser)]
#[command(
    name = "eha",
    version = VERSION,
    about = "Real-time EHA emulator: plant and controller processes on hard-periodic loops over iceoryx2, \
             under this supervisor; in-process simulation, replay, latency benchmarks, machine checks",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check this machine for real-time work: kernel, scheduling rights, memory locking, clocks, and a
    /// measured 2-second wake-up latency of a bare 10 kHz loop.
    Doctor(tools::doctor::DoctorArgs),
    /// Latency benchmark suite: `--loop` the executor's loop against a bare clock_nanosleep loop, `--ipc` the
    /// project's channels against raw iceoryx2, `--e2e` sensor -> applied command in the running two-process
    /// system; all three without a part flag, at --period/--rate, under --load.
    Bench(tools::bench::BenchArgs),
    /// Run a scenario with the two real-time processes (eha-plant, eha-control) under this supervisor, in
    /// real time (default) or lockstep; writes the same run directory as `eha sim`, plus the applied inputs
    /// (schedule.json) for `eha replay`.
    Run(running::run_cmd::RunArgs),
    /// The two-process system on a repeating mission profile for `--duration`: an interval log and
    /// per-interval figures (latency, misses, page faults, context switches, RSS, allocations), report.json
    /// with a `soak` key, plots. Ctrl-C ends it early with the report of what ran.
    Soak(running::soak::SoakArgs),
    /// Remove what killed runs left behind (iceoryx2 resources of dead nodes, stale record rings).
    Clean(running::clean::CleanArgs),
    /// Re-execute a run of `eha run` in one process with its applied inputs and check its trace hash.
    Replay(studies::replay::ReplayArgs),
    /// Run a scenario in process (plant and controller in one thread, logical clock): the deterministic
    /// reference. Writes a run directory: report.json, trace.csv, the resolved scenario, parameters, plots.
    Sim(studies::sim_cmd::SimArgs),
    /// Validate a scenario file without running it.
    Check(studies::scenarios::CheckArgs),
    /// List the built-in scenarios.
    Scenarios(studies::scenarios::ScenariosArgs),
    /// Reliability campaigns: a base scenario x faults x sweeps or Monte Carlo draws, in parallel or sharded.
    Campaign(studies::campaign::CampaignArgs),
    /// Print the default parameter file (every key, with units and sources).
    Params(studies::scenarios::ParamsArgs),
    /// Aerodynamic hinge torque of the elevator at a flight condition (paper eq. 14-19).
    Aero(tools::aero::AeroArgs),
    /// Live terminal view of a running `eha run` (attached to the supervisor's telemetry relay only): per
    /// loop latency percentiles and counters, the interlock, key signals with sparklines; `q` quits.
    Top(tools::top::TopArgs),
    /// Print a shell completion script for eha (bash, zsh, fish, elvish, powershell) to stdout.
    Completions(CompletionsArgs),
    /// Print eha's manual page (roff, for man(1): `eha man > eha.1; man ./eha.1`) to stdout.
    Man,
    /// The peer process of `eha bench --ipc` (started by it, not by users).
    #[command(name = "__ipc-peer", hide = true)]
    IpcPeer(tools::bench_ipc::PeerArgs),
}

/// Arguments of `eha completions`.
#[derive(Debug, clap::Args)]
struct CompletionsArgs {
    /// The shell: bash, zsh, fish, elvish or powershell.
    shell: clap_complete::Shell,
}

/// `eha completions SHELL` and `eha man`: generated from the command-line definition itself.
fn print_generated(command: &Command) -> error::CliResult {
    let mut cmd = Cli::command();
    let mut out = std::io::stdout().lock();
    match command {
        Command::Completions(a) => clap_complete::generate(a.shell, &mut cmd, "eha", &mut out),
        _ => clap_mangen::Man::new(cmd)
            .render(&mut out)
            .map_err(|e| error::CliError::infra(format!("writing the manual page: {e}")))?,
    }
    Ok(error::EXIT_OK)
}

fn main() {
    // Under --json the errors too are JSON: one object on stderr.
    let json = std::env::args_os().skip(1).any(|a| a == "--json");
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => exit_on_usage_error(e, json),
    };
    if matches!(
        cli.command,
        Command::Scenarios(_)
            | Command::Params(_)
            | Command::Aero(_)
            | Command::Check(_)
            | Command::Completions(_)
            | Command::Man
    ) {
        // The printing commands end quietly when their reader goes (`eha scenarios | head`), as Unix tools
        // do, instead of panicking on the write. The commands that run processes keep Rust's default (the
        // signal ignored): a closed stdout must not kill a supervisor whose children are running.
        // SAFETY: setting a signal's disposition to the default before any thread is started.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    let result = match &cli.command {
        Command::Doctor(a) => tools::doctor::run(a),
        Command::Bench(a) => tools::bench::run(a),
        Command::Aero(a) => tools::aero::run(a),
        Command::IpcPeer(a) => tools::bench_ipc::run_peer(a),
        Command::Run(a) => running::run_cmd::run(a),
        Command::Soak(a) => running::soak::soak(a),
        Command::Sim(a) => studies::sim_cmd::run(a),
        Command::Replay(a) => studies::replay::run(a),
        Command::Clean(a) => running::clean::run(a),
        Command::Check(a) => studies::scenarios::check(a),
        Command::Scenarios(a) => studies::scenarios::list(a),
        Command::Campaign(a) => studies::campaign::run(a),
        Command::Params(a) => studies::scenarios::params(a),
        Command::Completions(_) | Command::Man => print_generated(&cli.command),
        Command::Top(a) => tools::top::run(a),
    };
    let code = match result {
        Ok(code) => code,
        Err(e) => {
            let code = e.exit_code();
            if json {
                eprintln!("{}", error::json_error(&e.to_string(), code));
            } else {
                eprintln!("eha: error: {e}");
            }
            code
        }
    };
    std::process::exit(code);
}

/// Help and version go to stdout with exit 0; any other command-line error is clap's own message (what is
/// wrong, a did-you-mean tip where there is one, the usage line) on stderr, exit 2; under `--json` it is
/// one JSON object on stderr.
fn exit_on_usage_error(e: clap::Error, json: bool) -> ! {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    if json {
        let text = e.render().to_string();
        let text = text.trim().strip_prefix("error: ").unwrap_or(text.trim());
        eprintln!("{}", error::json_error(text, error::EXIT_INVALID));
        std::process::exit(error::EXIT_INVALID);
    }
    // clap exits 2 on a usage error.
    e.exit();
}
