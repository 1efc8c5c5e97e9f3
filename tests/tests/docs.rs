//! The repository's documents are its own: no file (`*.rs`, `*.toml`, `*.md`, `*.py`, outside `target/`)
//! refers to a document that is not in the repository (the design notes the project started from lived
//! outside it), every citation of the design by section ("docs/DESIGN.md section 2", "sections 5 and 8",
//! "section 2, contract 3") names a section and contract that exist, a quoted section of the parameter
//! document exists, every `docs/<name>.md` named exists, and every relative Markdown link resolves.
//!
//! Comments are read as prose: a citation broken over two comment lines ("... (docs/DESIGN.md" then
//! "section 2)") is joined before it is read. `EHA_CHECK_ROOT` checks another checkout instead of this one
//! (e.g. a copy with a sweep of the references applied, to try it before committing).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The documents' names, spelled so that this file does not cite them itself.
const DESIGN: &str = concat!("DESIGN", ".md");
const PARAMETERS: &str = concat!("PARAMETERS", ".md");

/// Names of files that lived beside the repository, never in it.
const OUTSIDE: &[&str] = &[
    concat!("shared", "/"),
    concat!("STYLE", ".md"),
    concat!("baseline-hashes", ".txt"),
    concat!("000_fb729dbfa6c6", "7e5e"),
];

fn root() -> PathBuf {
    match std::env::var_os("EHA_CHECK_ROOT") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."),
    }
}

/// Every file of the kinds checked, relative to the root, sorted; build outputs, run directories and VCS
/// data are skipped.
fn files(root: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if path.is_dir() {
                if !matches!(name.as_str(), "target" | "runs" | ".git") {
                    walk(root, &path, out);
                }
            } else if [".rs", ".toml", ".md", ".py"]
                .iter()
                .any(|ext| name.ends_with(ext))
            {
                if let Ok(rel) = path.strip_prefix(root) {
                    out.push(rel.to_path_buf());
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(root, root, &mut out);
    out.sort();
    out
}

/// A file as prose: its lines without indentation and comment markers, joined by single spaces, with the
/// line number of every byte offset where a line starts.
struct Prose {
    text: String,
    starts: Vec<(usize, usize)>,
}

impl Prose {
    fn new(source: &str) -> Prose {
        let mut text = String::new();
        let mut starts = Vec::new();
        for (i, line) in source.lines().enumerate() {
            let mut l = line.trim();
            for marker in ["//!", "///", "//", "#", "*"] {
                if let Some(rest) = l.strip_prefix(marker) {
                    l = rest.trim_start();
                    break;
                }
            }
            starts.push((text.len(), i + 1));
            text.push_str(l);
            text.push(' ');
        }
        Prose { text, starts }
    }

    /// The line number of byte offset `at`.
    fn line(&self, at: usize) -> usize {
        let i = self.starts.partition_point(|&(start, _)| start <= at);
        self.starts.get(i.saturating_sub(1)).map_or(0, |&(_, l)| l)
    }
}

/// The section numbers (`## 2. ...`) and the contract numbers (the numbered list of section 2) of the
/// design document.
fn design_sections(design: &str) -> (BTreeSet<u32>, BTreeSet<u32>) {
    let mut sections = BTreeSet::new();
    let mut contracts = BTreeSet::new();
    let mut current = None;
    for line in design.lines() {
        if let Some(rest) = line.strip_prefix("## ") {
            current = rest
                .split('.')
                .next()
                .and_then(|n| n.trim().parse::<u32>().ok());
            sections.extend(current);
        } else if current == Some(2) {
            if let Some((n, _)) = line.split_once(". ") {
                if let Ok(n) = n.parse::<u32>() {
                    contracts.insert(n);
                }
            }
        }
    }
    (sections, contracts)
}

/// The headings of a Markdown document, lowercase, without their `#`s.
fn headings(doc: &str) -> Vec<String> {
    doc.lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| l.trim_start_matches('#').trim().to_lowercase())
        .collect()
}

/// What follows a citation of the design: the section numbers and the contract number it names, if any
/// (`section 2`, `sections 5 and 8`, `sections 1, 2 and 3`, `section 2, contract 3`, `§4`).
fn cited(after: &str) -> (Vec<u32>, Option<u32>) {
    let s = after.trim_start().trim_start_matches('(').trim_start();
    let rest = if let Some(r) = s.strip_prefix("sections") {
        r
    } else if let Some(r) = s.strip_prefix("section") {
        r
    } else if let Some(r) = s.strip_prefix('§') {
        r.trim_start_matches('§')
    } else {
        return (Vec::new(), None);
    };
    let mut numbers = Vec::new();
    let mut r = rest;
    loop {
        r = r.trim_start();
        let digits: String = r.chars().take_while(char::is_ascii_digit).collect();
        if digits.is_empty() {
            break;
        }
        numbers.extend(digits.parse::<u32>().ok());
        r = &r[digits.len()..];
        let t = r.trim_start();
        let next = if let Some(t) = t.strip_prefix("and ") {
            t
        } else if let Some(t) = t.strip_prefix(',') {
            t
        } else {
            break;
        };
        if !next.trim_start().starts_with(|c: char| c.is_ascii_digit()) {
            break;
        }
        r = next;
    }
    let contract = r
        .trim_start()
        .strip_prefix(',')
        .map(str::trim_start)
        .and_then(|t| t.strip_prefix("contract "))
        .and_then(|t| {
            let d: String = t.chars().take_while(char::is_ascii_digit).collect();
            d.parse::<u32>().ok()
        });
    (numbers, contract)
}

/// Every reference problem in the tree under `root`, as `path:line: what`.
fn problems(root: &Path) -> Vec<String> {
    let design = std::fs::read_to_string(root.join("docs").join(DESIGN)).unwrap_or_default();
    let parameters =
        std::fs::read_to_string(root.join("docs").join(PARAMETERS)).unwrap_or_default();
    let mut out = Vec::new();
    if design.is_empty() || parameters.is_empty() {
        out.push(format!("docs/{DESIGN} or docs/{PARAMETERS} is missing"));
    }
    let (sections, contracts) = design_sections(&design);
    let parameter_headings = headings(&parameters);
    let this = Path::new("tests").join("tests").join("docs.rs");
    for rel in files(root) {
        if rel == this {
            continue;
        }
        let Ok(source) = std::fs::read_to_string(root.join(&rel)) else {
            continue;
        };
        let prose = Prose::new(&source);
        let text = &prose.text;
        let in_docs = rel.starts_with("docs");
        let is_md = rel.extension().is_some_and(|e| e == "md");
        let at = |i: usize| format!("{}:{}", rel.display(), prose.line(i));
        for name in OUTSIDE {
            for (i, _) in text.match_indices(name) {
                out.push(format!(
                    "{}: refers to `{name}`, outside the repository",
                    at(i)
                ));
            }
        }
        for doc in [DESIGN, PARAMETERS] {
            for (i, _) in text.match_indices(doc) {
                let before = &text[..i];
                let after = &text[i + doc.len()..];
                if before.ends_with("docs/") {
                    if doc == DESIGN {
                        let (numbers, contract) = cited(after);
                        for n in numbers {
                            if !sections.contains(&n) {
                                out.push(format!("{}: docs/{doc} has no section {n}", at(i)));
                            }
                        }
                        if let Some(c) = contract {
                            if !contracts.contains(&c) {
                                out.push(format!(
                                    "{}: docs/{doc} section 2 has no contract {c}",
                                    at(i)
                                ));
                            }
                        }
                    } else if let Some(quoted) = after.trim_start().strip_prefix('"') {
                        let name = quoted.split('"').next().unwrap_or("").to_lowercase();
                        if !parameter_headings.iter().any(|h| h.starts_with(&name)) {
                            out.push(format!("{}: docs/{doc} has no section \"{name}\"", at(i)));
                        }
                    }
                } else if !(in_docs && is_md && before.ends_with("](")) {
                    out.push(format!(
                        "{}: `{doc}` without `docs/`: name the repository's docs/{doc}",
                        at(i)
                    ));
                }
            }
        }
        // Every docs/<name>.md named exists.
        for (i, _) in text.match_indices("docs/") {
            let name: String = text[i + 5..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
                .collect();
            if let Some(stem) = name
                .strip_suffix(".md")
                .or_else(|| name.find(".md").map(|e| &name[..e]))
            {
                if !root.join("docs").join(format!("{stem}.md")).is_file() {
                    out.push(format!("{}: docs/{stem}.md does not exist", at(i)));
                }
            }
        }
        // Relative Markdown links resolve.
        if is_md {
            let dir = rel.parent().unwrap_or(Path::new(""));
            for (i, _) in source.match_indices("](") {
                let target: String = source[i + 2..].chars().take_while(|&c| c != ')').collect();
                let path = target.split('#').next().unwrap_or("");
                if path.is_empty() || path.contains("://") || path.starts_with("mailto:") {
                    continue;
                }
                if !root.join(dir).join(path).exists() {
                    let line = source[..i].lines().count().max(1);
                    out.push(format!(
                        "{}:{line}: link target `{target}` does not exist",
                        rel.display()
                    ));
                }
            }
        }
    }
    out
}

#[test]
fn no_file_refers_to_a_document_outside_the_repository_and_every_citation_lands() {
    let root = root();
    let found = problems(&root);
    assert!(
        found.is_empty(),
        "{} reference problem(s) under {}:\n{}",
        found.len(),
        root.display(),
        found.join("\n")
    );
}

#[test]
fn the_design_has_the_sections_and_contracts_the_code_cites() {
    let design = std::fs::read_to_string(root().join("docs").join(DESIGN)).expect("docs/DESIGN.md");
    let (sections, contracts) = design_sections(&design);
    assert_eq!(sections, (1..=9).collect::<BTreeSet<u32>>());
    assert_eq!(contracts, (1..=4).collect::<BTreeSet<u32>>());
}

#[test]
fn citations_are_read_as_written() {
    assert_eq!(cited(" section 2)"), (vec![2], None));
    assert_eq!(cited(" sections 5 and 8)."), (vec![5, 8], None));
    assert_eq!(cited(" sections 1, 2 and 3"), (vec![1, 2, 3], None));
    assert_eq!(cited(" section 2, contract 3)"), (vec![2], Some(3)));
    assert_eq!(cited(" section 4, controller layer"), (vec![4], None));
    assert_eq!(cited(" (section 8: median"), (vec![8], None));
    assert_eq!(cited(" §4"), (vec![4], None));
    assert_eq!(cited(" fixes the signs"), (vec![], None));
    let p = Prose::new("//! see (docs/DESIGN.md\n//! section 2): x\n# y\n");
    assert_eq!(p.text, "see (docs/DESIGN.md section 2): x y ");
    assert_eq!(p.line(p.text.find("section").unwrap()), 2);
}
