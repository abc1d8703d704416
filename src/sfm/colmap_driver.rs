//! Runs the `colmap` executable: finds it (with an install hint when it is missing), runs one
//! step headless with its stdout and stderr appended to a log file, reports progress parsed
//! from COLMAP's output, and turns a failed step into an error quoting the end of its output.

use std::collections::VecDeque;
use std::ffi::OsString;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};

/// Lines of a failed step's output quoted in its error.
pub const ERROR_TAIL_LINES: usize = 15;

/// The install hint for a missing `colmap`.
pub const INSTALL_HINT: &str = "install it with `apt-get install -y colmap` (Debian/Ubuntu), or name the executable \
                                with the PHOTOFUSE_COLMAP environment variable";

/// An error of the SfM stage that names `path` (the log, the photo folder). One constructor, so
/// the variant can change in one place if the crate grows a dedicated one.
pub(crate) fn sfm_error(path: impl Into<PathBuf>, message: impl Into<String>) -> Error {
    Error::io(path, std::io::Error::other(message.into()))
}

/// Checks that `exe` runs (`colmap help`) and returns the first line it prints, e.g.
/// "COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo". A missing executable is an
/// error that says how to install it.
pub fn probe(exe: &Path) -> Result<String> {
    let out = headless(exe).arg("help").stdin(Stdio::null()).output().map_err(|e| spawn_error(exe, e))?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let first = text.lines().map(str::trim).find(|l| !l.is_empty()).unwrap_or("").to_string();
    if !first.to_ascii_lowercase().contains("colmap") {
        return Err(sfm_error(
            exe,
            format!("does not look like COLMAP (`{} help` printed `{first}`); {INSTALL_HINT}", exe.display()),
        ));
    }
    Ok(first)
}

fn spawn_error(exe: &Path, e: std::io::Error) -> Error {
    match e.kind() {
        std::io::ErrorKind::NotFound => Error::io(
            exe,
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("COLMAP is needed for SfM but was not found; {INSTALL_HINT}"),
            ),
        ),
        std::io::ErrorKind::PermissionDenied => Error::io(
            exe,
            std::io::Error::new(std::io::ErrorKind::PermissionDenied, format!("cannot run it (not executable?): {e}")),
        ),
        _ => Error::io(exe, e),
    }
}

fn headless(exe: &Path) -> Command {
    let mut c = Command::new(exe);
    // COLMAP links Qt; without a display it must not try to open one.
    c.env("QT_QPA_PLATFORM", "offscreen");
    c
}

/// One COLMAP subcommand with its arguments.
#[derive(Debug, Clone)]
pub struct Step {
    /// The subcommand, e.g. `feature_extractor`.
    pub command: &'static str,
    pub args: Vec<OsString>,
}

impl Step {
    pub fn new(command: &'static str) -> Self {
        Step { command, args: Vec::new() }
    }

    /// Appends `--name value`.
    pub fn opt(mut self, name: &str, value: impl Into<OsString>) -> Self {
        self.args.push(format!("--{name}").into());
        self.args.push(value.into());
        self
    }
}

/// Runs `step` with `exe`, appending a header line and everything the step prints to `log`.
/// `on_line` sees every output line as it comes (for progress). A step that cannot start, or
/// exits unsuccessfully, is an error naming the log and quoting the last lines of its output.
pub fn run_step(
    exe: &Path,
    step: &Step,
    log: &Arc<Mutex<File>>,
    log_path: &Path,
    on_line: &mut dyn FnMut(&str),
) -> Result<()> {
    let shown: Vec<String> = step.args.iter().map(|a| a.to_string_lossy().into_owned()).collect();
    let command_line = format!("{} {} {}", exe.display(), step.command, shown.join(" "));
    write_log(log, log_path, &format!("\n$ {command_line}\n"))?;
    let mut child = headless(exe)
        .arg(step.command)
        .args(&step.args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| spawn_error(exe, e))?;
    let tail = Arc::new(Mutex::new(VecDeque::with_capacity(ERROR_TAIL_LINES + 1)));
    let (stdout, stderr) = (child.stdout.take().expect("piped"), child.stderr.take().expect("piped"));
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let readers: Vec<_> = [Box::new(stdout) as Box<dyn Read + Send>, Box::new(stderr)]
        .into_iter()
        .map(|stream| {
            let (log, tail, tx) = (Arc::clone(log), Arc::clone(&tail), tx.clone());
            std::thread::spawn(move || -> std::io::Result<()> {
                for line in BufReader::new(stream).split(b'\n') {
                    let line = String::from_utf8_lossy(&line?).trim_end_matches('\r').to_string();
                    {
                        let mut f = log.lock().unwrap_or_else(|p| p.into_inner());
                        writeln!(f, "{line}")?;
                    }
                    let mut t = tail.lock().unwrap_or_else(|p| p.into_inner());
                    if t.len() == ERROR_TAIL_LINES {
                        t.pop_front();
                    }
                    t.push_back(line.clone());
                    drop(t);
                    let _ = tx.send(line);
                }
                Ok(())
            })
        })
        .collect();
    drop(tx);
    // Progress callbacks run here, on the caller's thread.
    for line in rx {
        on_line(&line);
    }
    let status = child.wait().map_err(|e| Error::io(exe, e))?;
    for r in readers {
        r.join()
            .unwrap_or_else(|_| Err(std::io::Error::other("log reader panicked")))
            .map_err(|e| Error::io(log_path, e))?;
    }
    log.lock().unwrap_or_else(|p| p.into_inner()).flush().map_err(|e| Error::io(log_path, e))?;
    if !status.success() {
        let t = tail.lock().unwrap_or_else(|p| p.into_inner());
        return Err(sfm_error(
            log_path,
            format!(
                "`colmap {}` failed ({status}); the full output is in this log, which ends:\n{}",
                step.command,
                quote(t.iter())
            ),
        ));
    }
    Ok(())
}

/// Lines indented for an error message.
pub(crate) fn quote<'a>(lines: impl Iterator<Item = &'a String>) -> String {
    lines.map(|l| format!("    {l}")).collect::<Vec<_>>().join("\n")
}

/// The last `n` lines of the log file (for errors after a step that succeeded but produced
/// nothing usable).
pub fn log_tail(log_path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(log_path).unwrap_or_default();
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    quote(lines[lines.len().saturating_sub(n)..].iter())
}

/// Creates (truncates) the log file.
pub fn open_log(path: &Path) -> Result<Arc<Mutex<File>>> {
    let f = File::create(path).map_err(|e| Error::io(path, e))?;
    Ok(Arc::new(Mutex::new(f)))
}

fn write_log(log: &Arc<Mutex<File>>, log_path: &Path, text: &str) -> Result<()> {
    let mut f = log.lock().unwrap_or_else(|p| p.into_inner());
    f.write_all(text.as_bytes()).map_err(|e| Error::io(log_path, e))
}

/// What a line of COLMAP 3.8 output says about progress, where it says anything.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineProgress {
    /// `Processed file [i/n]` (feature extraction): photo i of n done.
    Extracted { done: usize, total: usize },
    /// `Matching block [i/n, j/m]` (exhaustive) or `Matching image [i/n]` (sequential).
    Matched { done: usize, total: usize },
    /// `Initializing with image pair #a and #b`: two photos registered.
    Initialized,
    /// `Registering image #id (k)`: the k-th photo is being registered.
    Registering { count: usize },
}

/// Parses one output line (see [`LineProgress`]).
pub fn parse_progress(line: &str) -> Option<LineProgress> {
    if let Some(rest) = after(line, "Processed file [") {
        let (done, total) = fraction(rest)?;
        return Some(LineProgress::Extracted { done, total });
    }
    if let Some(rest) = after(line, "Matching block [") {
        // Blocks of pairs: [i/n, j/m] → done (i-1)·m + j of n·m.
        let (a, b) = rest.split_once(',')?;
        let (i, n) = fraction(a)?;
        let (j, m) = fraction(b.trim_start())?;
        return Some(LineProgress::Matched { done: (i.saturating_sub(1)) * m + j, total: n * m });
    }
    if let Some(rest) = after(line, "Matching image [") {
        let (done, total) = fraction(rest)?;
        return Some(LineProgress::Matched { done, total });
    }
    if after(line, "Initializing with image pair").is_some() {
        return Some(LineProgress::Initialized);
    }
    if let Some(rest) = after(line, "Registering image #") {
        let open = rest.find('(')?;
        let close = rest[open..].find(')')? + open;
        let count = rest[open + 1..close].trim().parse().ok()?;
        return Some(LineProgress::Registering { count });
    }
    None
}

fn after<'a>(line: &'a str, marker: &str) -> Option<&'a str> {
    line.find(marker).map(|i| &line[i + marker.len()..])
}

/// "i/n..." → (i, n).
fn fraction(s: &str) -> Option<(usize, usize)> {
    let (a, b) = s.split_once('/')?;
    let digits: String = b.chars().take_while(|c| c.is_ascii_digit()).collect();
    Some((a.trim().parse().ok()?, digits.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes an executable script from a child `sh` (as `tests/common::write_executable`
    /// does): a file this threaded process held open for writing could be inherited by a child
    /// another test forks, and running it then fails with ETXTBSY.
    fn write_executable(path: &Path, text: &str) {
        let mut child = Command::new("sh")
            .args(["-c", "cat > \"$1\" && chmod 755 \"$1\"", "sh"])
            .arg(path)
            .stdin(Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
        assert!(child.wait().unwrap().success(), "writing {} failed", path.display());
    }

    #[test]
    fn progress_lines_of_colmap_3_8() {
        assert_eq!(parse_progress("Processed file [3/11]"), Some(LineProgress::Extracted { done: 3, total: 11 }));
        assert_eq!(
            parse_progress("Matching block [1/2, 2/2] in 3.1s"),
            Some(LineProgress::Matched { done: 2, total: 4 })
        );
        assert_eq!(parse_progress("Matching image [4/9] in 0.2s"), Some(LineProgress::Matched { done: 4, total: 9 }));
        assert_eq!(parse_progress("Initializing with image pair #3 and #4"), Some(LineProgress::Initialized));
        assert_eq!(parse_progress("Registering image #7 (5)"), Some(LineProgress::Registering { count: 5 }));
        assert_eq!(parse_progress("Bundle adjustment report"), None);
        assert_eq!(parse_progress("Processed file [x/11]"), None);
    }

    #[test]
    fn missing_executable_says_how_to_install() {
        let e = probe(Path::new("/nonexistent/bin/colmap")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/bin/colmap") && e.contains("apt-get install -y colmap"), "{e}");
        assert!(e.contains("PHOTOFUSE_COLMAP"), "{e}");
    }

    #[test]
    fn a_program_that_is_not_colmap_is_refused() {
        // `true` exists everywhere, prints nothing and exits 0.
        let e = probe(Path::new("true")).unwrap_err().to_string();
        assert!(e.contains("does not look like COLMAP"), "{e}");
    }

    #[test]
    fn failed_step_quotes_its_output_and_logs_everything() {
        let d = tempfile::tempdir().unwrap();
        let script = d.path().join("fake");
        write_executable(
            &script,
            "#!/bin/sh\necho \"step $1\"\nfor i in $(seq 1 30); do echo line$i >&2; done\nexit 3\n",
        );
        let log_path = d.path().join("colmap.log");
        let log = open_log(&log_path).unwrap();
        let mut seen = 0usize;
        let step = Step::new("mapper").opt("database_path", "db");
        let e = run_step(&script, &step, &log, &log_path, &mut |_| seen += 1).unwrap_err().to_string();
        assert!(e.contains("colmap mapper` failed") && e.contains("line30") && !e.contains("line10\n"), "{e}");
        assert!(e.contains("colmap.log"), "{e}");
        assert_eq!(seen, 31);
        let text = std::fs::read_to_string(&log_path).unwrap();
        assert!(text.contains("mapper --database_path db") && text.contains("step mapper") && text.contains("line1\n"));
    }
}
