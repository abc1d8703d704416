//! The README's usage lines and the tool's `--help` agree: every subcommand has a usage line in
//! a ```sh block of README.md, every flag the README gives a subcommand exists in its `--help`,
//! and every flag its `--help` lists is in the README's lines for it (`--help` and the global
//! `--quiet` aside). `demo --help` says that the demo runs the whole pipeline.

use std::collections::{BTreeMap, BTreeSet};

mod common;
use common::photofuse;

/// The `--flag` tokens of a text.
fn flags(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let b = text.as_bytes();
    let mut i = 0;
    while let Some(k) = text[i..].find("--") {
        let start = i + k;
        let before_ok = start == 0 || !(b[start - 1].is_ascii_alphanumeric() || b[start - 1] == b'-');
        let mut end = start + 2;
        while end < b.len() && (b[end].is_ascii_lowercase() || b[end].is_ascii_digit() || b[end] == b'-') {
            end += 1;
        }
        if before_ok && end > start + 2 && b[start + 2].is_ascii_lowercase() {
            out.insert(text[start..end].to_string());
        }
        i = end;
    }
    out
}

/// The subcommands `photofuse <prefix> --help` lists (without `help`).
fn subcommands(prefix: &[&str]) -> Vec<String> {
    let mut args = prefix.to_vec();
    args.push("--help");
    let (ok, help, err) = photofuse(&args);
    assert!(ok, "{err}");
    let Some(start) = help.find("Commands:") else { return Vec::new() };
    help[start..]
        .lines()
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// Every leaf command ("run", "tiles plan", ...).
fn leaf_commands() -> Vec<String> {
    let mut out = Vec::new();
    for c in subcommands(&[]) {
        let subs = subcommands(&[&c]);
        if subs.is_empty() {
            out.push(c);
        } else {
            out.extend(subs.into_iter().map(|s| format!("{c} {s}")));
        }
    }
    out
}

/// The flags of the README's `photofuse ...` lines in ```sh blocks (continuations joined,
/// comments dropped), by leaf command.
fn readme_usage(commands: &[String]) -> BTreeMap<String, BTreeSet<String>> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut in_sh = false;
    let mut joined = String::new();
    for line in readme.lines() {
        if line.starts_with("```") {
            in_sh = line.trim() == "```sh";
            continue;
        }
        if !in_sh {
            continue;
        }
        let line = match line.find(" #") {
            Some(k) => &line[..k],
            None if line.trim_start().starts_with('#') => "",
            None => line,
        };
        joined.push_str(line.trim_end_matches('\\'));
        joined.push(' ');
        if line.trim_end().ends_with('\\') {
            continue;
        }
        let usage = std::mem::take(&mut joined);
        let Some(rest) = usage.trim().strip_prefix("photofuse ") else { continue };
        let words: Vec<&str> = rest.split_whitespace().collect();
        let command = commands
            .iter()
            .filter(|c| c.split(' ').zip(&words).all(|(a, b)| a == *b) && c.split(' ').count() <= words.len())
            .max_by_key(|c| c.len());
        let command = command.unwrap_or_else(|| panic!("README: `photofuse {rest}` names no subcommand"));
        out.entry(command.clone()).or_default().extend(flags(rest));
    }
    out
}

#[test]
fn every_subcommand_s_help_matches_the_readme_usage() {
    let commands = leaf_commands();
    assert!(commands.len() >= 14, "{commands:?}");
    let readme = readme_usage(&commands);
    let mut problems = Vec::new();
    for c in &commands {
        let Some(documented) = readme.get(c) else {
            problems.push(format!("`photofuse {c}` has no usage line in a ```sh block of README.md"));
            continue;
        };
        let mut args: Vec<&str> = c.split(' ').collect();
        args.push("--help");
        let (ok, help, err) = photofuse(&args);
        assert!(ok, "{err}");
        let options = &help[help.find("Options:").expect("an Options section")..];
        let offered: BTreeSet<String> = options
            .lines()
            .filter(|l| l.trim_start().starts_with('-'))
            .flat_map(|l| flags(l.split("  ").find(|p| !p.is_empty()).unwrap_or("")))
            .collect();
        let ignored = |f: &String| f == "--help" || f == "--quiet";
        for f in documented.iter().filter(|f| !offered.contains(*f) && !ignored(f)) {
            problems.push(format!("README gives `photofuse {c}` {f}, which its --help does not have"));
        }
        for f in offered.iter().filter(|f| !documented.contains(*f) && !ignored(f)) {
            problems.push(format!("`photofuse {c} --help` has {f}, which the README's usage for it does not give"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn demo_help_describes_the_whole_pipeline() {
    let (ok, top, _) = photofuse(&["--help"]);
    assert!(ok);
    let line = top.lines().find(|l| l.trim_start().starts_with("demo ")).expect("demo in the command list");
    assert!(line.contains("pipeline") && !line.contains("Generate an SfM-like cloud"), "{line}");
    let (ok, help, _) = photofuse(&["demo", "--help"]);
    assert!(ok);
    for word in ["SfM", "SICP", "correction", "report.html", "PSNR", "--registration"] {
        assert!(help.contains(word), "demo --help does not mention {word}:\n{help}");
    }
}
