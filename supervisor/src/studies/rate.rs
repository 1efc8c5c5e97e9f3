//! The `--rate` flag of `eha sim`, `eha run`, `eha soak` and `eha campaign run`: the run's base period,
//! given as a rate (`20kHz`, through `eha bench`'s rate parser) or as a period (`50us`, through the
//! scenario's `timing.period` parser), 100 Hz to 100 kHz (10 ms to 10 us). It overrides the scenario's
//! `timing.period` and the parameter file's `integrator.tick_period_ns` ([`super::sim::resolve_timing`]);
//! the scenario a run writes (or hands a child `eha run`) carries it as `timing.period`.

use rt_core::contract::scenario_check::{period_ns, PERIOD_MAX_NS, PERIOD_MIN_NS};
use rt_core::units::Ns;

use super::scenarios::Loaded;
use crate::error::CliError;

/// The `--rate` flag, flattened into each command that runs a scenario.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RateArg {
    /// Base rate of the plant and controller ticks, overriding the scenario's `timing.period`: a rate
    /// (10kHz, 20kHz, 50kHz) or a period (100us, 50us, 20us), 100Hz to 100kHz; the outer loops keep 1 kHz
    /// unless the scenario sets `timing.outer_loop_divider`.
    #[arg(long, value_name = "RATE")]
    pub rate: Option<String>,
}

impl RateArg {
    /// The period asked for, ns (None without the flag).
    pub fn period_ns(&self) -> Result<Option<u64>, CliError> {
        self.rate.as_deref().map(parse_run_rate).transpose()
    }
}

/// `20kHz` or `50us` -> the period in ns, 10 us to 10 ms; the error names the flag, the value and the range.
pub fn parse_run_rate(text: &str) -> Result<u64, CliError> {
    let range = format!(
        "{} to {} (100kHz to 100Hz), e.g. 10kHz, 20kHz, 50kHz or 100us, 50us, 20us",
        Ns(PERIOD_MIN_NS),
        Ns(PERIOD_MAX_NS)
    );
    let ns = if text.trim().to_ascii_lowercase().ends_with("hz") {
        crate::tools::bench::parse_rate(text)
            .map_err(|e| CliError::invalid(format!("{e}; a run's valid periods: {range}")))?
    } else {
        period_ns(text)
            .map_err(|e| CliError::invalid(format!("--rate {text}: {e} (valid {range})")))?
    };
    if !(PERIOD_MIN_NS..=PERIOD_MAX_NS).contains(&ns) {
        return Err(CliError::invalid(format!(
            "--rate {text}: out of range for a run (valid {range})"
        )));
    }
    Ok(ns)
}

/// Runs `l` at `period_ns` (`--rate`): the run takes it over the scenario's and the parameter file's, and
/// the scenario (as written for a child `eha run`, or to a run directory) carries it as `timing.period`.
/// Refused here, before anything runs, when the outer loops' period is not a whole number of such ticks.
pub fn apply(l: &mut Loaded, period_ns: u64) -> Result<(), CliError> {
    l.rate_ns = Some(period_ns);
    l.scenario.timing.period = Some(Ns(period_ns).to_string());
    super::sim::resolve_timing(&mut l.clone()).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_periods_name_the_same_tick() {
        assert_eq!(parse_run_rate("20kHz").unwrap(), 50_000);
        assert_eq!(parse_run_rate("50kHz").unwrap(), 20_000);
        assert_eq!(parse_run_rate("50us").unwrap(), 50_000);
        assert_eq!(parse_run_rate("10000Hz").unwrap(), 100_000);
    }

    #[test]
    fn bad_rates_name_the_flag_the_value_and_the_range() {
        for bad in ["200kHz", "50Hz", "fast", "5us", "30kHz", "20", "-50us"] {
            let e = parse_run_rate(bad).unwrap_err().to_string();
            assert!(e.contains("--rate") && e.contains(bad), "{bad}: {e}");
            assert!(e.contains("valid"), "{bad}: {e}");
        }
    }
}
