//! The helpers the text camera formats share: number formatting that round-trips f64
//! exactly, number parsing, a line-aware tokenizer and image-name relativisation. The formats
//! (Bundler, COLMAP, MeshLab) use these; nothing here knows any format.

use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// Formats an f64 so that parsing it gives the same value back (Rust's shortest round-trip
/// representation), in plain notation for magnitudes in [1e-4, 1e15) and in exponent notation
/// otherwise, so that no number runs to hundreds of digits. C's `strtod`, C++ streams and Qt's
/// `toDouble` all read both forms.
pub(crate) fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".to_string()
    } else if (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The bytes of a text file as UTF-8; the error names the file and the line of the first bad byte.
pub(crate) fn text_of<'a>(bytes: &'a [u8], path: &Path) -> Result<&'a str> {
    std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        Error::parse(path, format!("line {line}: not valid UTF-8 text"))
    })
}

/// Parses a finite number, or explains what was expected.
pub(crate) fn parse_f64(tok: &str) -> Option<f64> {
    tok.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Whitespace-separated tokens with the 1-based line each came from, for the text formats.
pub(crate) struct Tokens<'a> {
    path: &'a Path,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: std::str::SplitWhitespace<'a>,
    line: usize,
}

impl<'a> Tokens<'a> {
    /// Tokens of `text`, starting after the first `skip_lines` lines.
    pub(crate) fn new(text: &'a str, path: &'a Path, skip_lines: usize) -> Self {
        let mut lines = text.lines().enumerate();
        for _ in 0..skip_lines {
            lines.next();
        }
        Tokens { path, lines, current: "".split_whitespace(), line: skip_lines }
    }

    /// The line of the last token returned (or the last line read).
    pub(crate) fn line(&self) -> usize {
        self.line
    }

    pub(crate) fn next_token(&mut self) -> Option<&'a str> {
        loop {
            if let Some(t) = self.current.next() {
                return Some(t);
            }
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            self.current = l.split_whitespace();
        }
    }

    fn expect(&mut self, what: &dyn std::fmt::Display) -> Result<&'a str> {
        let line = self.line;
        self.next_token().ok_or_else(|| {
            Error::parse(self.path, format!("truncated: the file ends after line {line}, while reading {what}"))
        })
    }

    /// The next token as a finite f64.
    pub(crate) fn f64(&mut self, what: &dyn std::fmt::Display) -> Result<f64> {
        let t = self.expect(what)?;
        parse_f64(t).ok_or_else(|| {
            Error::parse(self.path, format!("line {}: expected a number for {what}, found `{t}`", self.line))
        })
    }

    /// The next token as an unsigned integer.
    pub(crate) fn u64(&mut self, what: &dyn std::fmt::Display) -> Result<u64> {
        let t = self.expect(what)?;
        t.parse::<u64>().map_err(|_| {
            Error::parse(
                self.path,
                format!("line {}: expected a non-negative integer for {what}, found `{t}`", self.line),
            )
        })
    }

    /// The next token as a signed integer.
    pub(crate) fn i64(&mut self, what: &dyn std::fmt::Display) -> Result<i64> {
        let t = self.expect(what)?;
        t.parse::<i64>().map_err(|_| {
            Error::parse(self.path, format!("line {}: expected an integer for {what}, found `{t}`", self.line))
        })
    }
}

/// The name a file in `dir` should use for `name`: relative names are kept as they are (they
/// are taken to be relative to `dir` already); absolute paths are made relative to `dir`
/// lexically (with `..` where needed), with `/` separators.
pub(crate) fn name_relative_to(name: &str, dir: &Path) -> String {
    let p = Path::new(name);
    if !p.is_absolute() {
        return name.to_string();
    }
    let base = std::path::absolute(if dir.as_os_str().is_empty() { Path::new(".") } else { dir })
        .unwrap_or_else(|_| dir.to_path_buf());
    let norm = |p: &Path| -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for c in p.components() {
            match c {
                Component::ParentDir => {
                    out.pop();
                }
                Component::CurDir => {}
                other => out.push(other.as_os_str().to_string_lossy().into_owned()),
            }
        }
        out
    };
    let (t, b) = (norm(p), norm(&base));
    if t.first() != b.first() {
        return name.to_string(); // another root or drive: keep it absolute
    }
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".to_string(); b.len() - common];
    parts.extend(t[common..].iter().cloned());
    parts.join("/")
}

/// Resolves an image name read from a file in `dir` to a path.
pub fn resolve_image_path(dir: &Path, name: &str) -> PathBuf {
    let p = Path::new(name);
    if p.is_absolute() { p.to_path_buf() } else { dir.join(p) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmt_round_trips() {
        for x in [0.0, 1.0, -0.1, 1e-300, 123456789.12345679, -4.9e-324, 1e300, 3.0e15, 0.000123, f64::MAX] {
            let s = fmt_f64(x);
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
            assert!(s.len() < 26, "{s}");
        }
    }

    #[test]
    fn relative_names() {
        assert_eq!(name_relative_to("img/a.jpg", Path::new("/x/y")), "img/a.jpg");
        assert_eq!(name_relative_to("/x/y/img/a.jpg", Path::new("/x/y")), "img/a.jpg");
        assert_eq!(name_relative_to("/x/img/a.jpg", Path::new("/x/y")), "../img/a.jpg");
    }
}
