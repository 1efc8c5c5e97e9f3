//! The README's command reference cannot drift from the binary: for every subcommand of the release `eha`
//! (nested ones too: `campaign run`, ...), every long flag its `--help` lists is in that command's row of the
//! README's "Command reference" table, and every flag the row names exists; every command has a row; any
//! flag the README mentions anywhere exists in some command (or is one of the few flags of other tools it
//! quotes). And the README's test command is the one `.ci/run` runs.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use tests::{release_bin, run_with_timeout};

/// Flags the README quotes that belong to other tools (cargo, cyclictest) or to `eha` itself.
const OTHER_TOOLS_FLAGS: &[&str] = &[
    "--release",
    "--workspace",
    "--check",
    "--all-targets",
    "--histfile",
    "--help",
    "--version",
];

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn readme() -> String {
    std::fs::read_to_string(workspace().join("README.md")).expect("README.md")
}

/// `eha <path> --help`.
fn help(path: &[String]) -> String {
    let out = run_with_timeout(
        Command::new(release_bin("eha")).args(path).arg("--help"),
        Duration::from_secs(30),
    );
    assert!(
        out.status.success(),
        "eha {} --help: {}",
        path.join(" "),
        out.stderr
    );
    out.stdout
}

/// The lines of the help section that starts with `title` (e.g. "Options:"), up to the next blank line
/// followed by another section.
fn section<'a>(text: &'a str, title: &str) -> Vec<&'a str> {
    let mut lines = text.lines().skip_while(|l| l.trim() != title);
    if lines.next().is_none() {
        return Vec::new();
    }
    lines
        .take_while(|l| l.is_empty() || l.starts_with(' '))
        .collect()
}

/// The subcommands a help text lists (without clap's `help`).
fn subcommands(text: &str) -> Vec<String> {
    section(text, "Commands:")
        .iter()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect()
}

/// Every `--flag` token in `text` (letters, digits and inner dashes after the two dashes).
fn flags_in(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i + 2 < bytes.len() {
        let starts = bytes[i] == b'-'
            && bytes[i + 1] == b'-'
            && bytes[i + 2].is_ascii_lowercase()
            && (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'-'));
        if starts {
            let mut j = i + 2;
            while j < bytes.len() && (bytes[j].is_ascii_alphanumeric() || bytes[j] == b'-') {
                j += 1;
            }
            out.insert(text[i..j].trim_end_matches('-').to_string());
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The long flags a `--help` text lists under "Options:" (its option lines, not their descriptions).
fn help_flags(text: &str) -> BTreeSet<String> {
    section(text, "Options:")
        .iter()
        .filter_map(|l| {
            // "-h, --help", "--mode <MODE>  ...": an option line starts with a dash, and its option is the
            // first `--word` before two spaces (descriptions, on the same or the next lines, are not read).
            let l = l.trim_start();
            if !l.starts_with('-') {
                return None;
            }
            let head = l.split("  ").next().unwrap_or("");
            flags_in(head).into_iter().next()
        })
        .filter(|f| f != "--help" && f != "--version")
        .collect()
}

/// Every command path of the binary: `["run"]`, `["campaign", "run"]`, ... (a command with subcommands is
/// not a row of its own).
fn command_paths() -> Vec<(Vec<String>, String)> {
    let mut out = Vec::new();
    let mut todo: Vec<Vec<String>> = subcommands(&help(&[]))
        .into_iter()
        .map(|c| vec![c])
        .collect();
    while let Some(path) = todo.pop() {
        let text = help(&path);
        let subs = subcommands(&text);
        if subs.is_empty() {
            out.push((path, text));
        } else {
            for s in subs {
                let mut p = path.clone();
                p.push(s);
                todo.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The rows of the README's "Command reference" table: (command, the whole row).
fn reference_rows(readme: &str) -> Vec<(String, String)> {
    let body: Vec<&str> = readme
        .lines()
        .skip_while(|l| l.trim() != "## Command reference")
        .skip(1)
        .take_while(|l| !l.starts_with("## "))
        .collect();
    assert!(
        !body.is_empty(),
        "README.md has no `## Command reference` section"
    );
    body.iter()
        .filter(|l| l.starts_with("| `eha "))
        .map(|l| {
            let first = l
                .trim_start_matches("| `")
                .split('`')
                .next()
                .unwrap_or("")
                .to_string();
            (first, l.to_string())
        })
        .collect()
}

#[test]
fn every_command_and_flag_of_the_help_is_in_the_readme_and_nothing_else() {
    let readme = readme();
    let rows = reference_rows(&readme);
    let mut problems = Vec::new();
    let mut known_flags: BTreeSet<String> =
        OTHER_TOOLS_FLAGS.iter().map(|s| s.to_string()).collect();
    let commands = command_paths();
    assert!(commands.len() >= 17, "commands found: {commands:?}");
    for (path, text) in &commands {
        let name = format!("eha {}", path.join(" "));
        let want = help_flags(text);
        known_flags.extend(want.iter().cloned());
        let Some((_, row)) = rows.iter().find(|(c, _)| *c == name) else {
            problems.push(format!("no row `{name}` in the README's command reference"));
            continue;
        };
        let have = flags_in(row);
        for f in want.difference(&have) {
            problems.push(format!(
                "`{name}`: {f} (in --help) is missing from its README row"
            ));
        }
        for f in have.difference(&want) {
            problems.push(format!(
                "`{name}`: {f} (in the README row) is not in --help"
            ));
        }
    }
    for (c, _) in &rows {
        if !commands
            .iter()
            .any(|(p, _)| format!("eha {}", p.join(" ")) == *c)
        {
            problems.push(format!("README row `{c}` is not a command of eha"));
        }
    }
    for f in flags_in(&readme) {
        if !known_flags.contains(&f) {
            problems.push(format!("README mentions {f}, which no eha command has"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_flag_scanner_reads_help_and_tables() {
    let help =
        "Usage: eha x [OPTIONS]\n\nOptions:\n      --mode <MODE>  realtime or --other\n      \
                --no-pm-qos\n          Do not, as --laptop does\n  -h, --help     Print help\n";
    let got: Vec<String> = help_flags(help).into_iter().collect();
    assert_eq!(got, ["--mode", "--no-pm-qos"]);
    let row = "| `eha run` | `[S]` | `--mode realtime\\|lockstep`, `--out DIR` | a-b --x |";
    let got: Vec<String> = flags_in(row).into_iter().collect();
    assert_eq!(got, ["--mode", "--out", "--x"]);
    assert!(flags_in("a--b c---d").is_empty());
}

#[test]
fn the_readme_test_command_is_the_one_ci_runs() {
    let command = "cargo build --release --workspace && cargo test --workspace";
    let ci = std::fs::read_to_string(workspace().join(".ci/run")).expect(".ci/run");
    assert!(
        ci.lines().any(|l| l.trim() == command),
        ".ci/run does not run `{command}`"
    );
    let readme = readme();
    assert!(
        readme.lines().any(|l| l.trim() == command),
        "the README does not show `{command}`"
    );
    assert!(
        readme
            .lines()
            .any(|l| l.trim() == "cargo build --release --workspace && target/release/eha run"),
        "the README does not show the main command"
    );
}
