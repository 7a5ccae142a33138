//! Splitting one CSV line into fields, guessing the delimiter, reading numbers.
//!
//! The dialect is RFC 4180 without multi-line fields: a field may be quoted
//! with `"` (a delimiter inside quotes is text, `""` is a quote), spaces
//! around a field are dropped, and with [`Delimiter::Whitespace`] any run of
//! spaces and tabs separates fields (quotes are then plain characters).

use std::borrow::Cow;
use std::fmt;
use std::str::FromStr;

/// What separates the fields of a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delimiter {
    /// One byte: `,` `;` `\t` `|` …
    Byte(u8),
    /// Any run of spaces and tabs (leading and trailing ones ignored).
    Whitespace,
}

impl fmt::Display for Delimiter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Delimiter::Byte(b'\t') => f.write_str("tab"),
            Delimiter::Byte(b) => write!(f, "`{}`", *b as char),
            Delimiter::Whitespace => f.write_str("whitespace"),
        }
    }
}

impl Delimiter {
    /// A plain name: `,` `;` `tab` `whitespace` …
    pub fn name(&self) -> String {
        match self {
            Delimiter::Byte(b'\t') => "tab".into(),
            Delimiter::Byte(b) => (*b as char).to_string(),
            Delimiter::Whitespace => "whitespace".into(),
        }
    }
}

impl FromStr for Delimiter {
    type Err = String;

    /// `,` `;` `|`, `tab` (or `\t`, or a tab character), `space` or
    /// `whitespace` (runs of spaces and tabs).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "tab" | "\\t" | "\t" => Ok(Delimiter::Byte(b'\t')),
            "space" | "whitespace" | " " => Ok(Delimiter::Whitespace),
            "comma" => Ok(Delimiter::Byte(b',')),
            "semicolon" => Ok(Delimiter::Byte(b';')),
            _ if s.len() == 1 && s.as_bytes()[0].is_ascii_punctuation() && s != "\"" => {
                Ok(Delimiter::Byte(s.as_bytes()[0]))
            }
            _ => Err(format!(
                "unknown delimiter `{s}` (use auto, `,`, `;`, `|`, tab or space)"
            )),
        }
    }
}

/// Splits `line` into trimmed field ranges (byte offsets into `line`),
/// quotes still included. Fails on an unterminated quote or on text after a
/// closing quote.
pub fn split(line: &[u8], delim: Delimiter, out: &mut Vec<(usize, usize)>) -> Result<(), String> {
    out.clear();
    match delim {
        Delimiter::Whitespace => {
            let mut i = 0;
            while i < line.len() {
                while i < line.len() && is_blank(line[i]) {
                    i += 1;
                }
                let start = i;
                while i < line.len() && !is_blank(line[i]) {
                    i += 1;
                }
                if start < i {
                    out.push((start, i));
                }
            }
            Ok(())
        }
        Delimiter::Byte(d) => {
            let mut i = 0;
            loop {
                // Skip leading blanks, then either a quoted or a bare field.
                while i < line.len() && is_blank(line[i]) && line[i] != d {
                    i += 1;
                }
                let field_start = i;
                if line.get(i) == Some(&b'"') {
                    i += 1;
                    loop {
                        match line.get(i) {
                            None => {
                                return Err(format!(
                                    "unterminated quote in field {}",
                                    out.len() + 1
                                ));
                            }
                            Some(b'"') if line.get(i + 1) == Some(&b'"') => i += 2,
                            Some(b'"') => {
                                i += 1;
                                break;
                            }
                            Some(_) => i += 1,
                        }
                    }
                    let field_end = i;
                    while i < line.len() && is_blank(line[i]) && line[i] != d {
                        i += 1;
                    }
                    if i < line.len() && line[i] != d {
                        return Err(format!(
                            "text after the closing quote of field {}",
                            out.len() + 1
                        ));
                    }
                    out.push((field_start, field_end));
                } else {
                    while i < line.len() && line[i] != d {
                        i += 1;
                    }
                    let mut end = i;
                    while end > field_start && is_blank(line[end - 1]) {
                        end -= 1;
                    }
                    out.push((field_start, end));
                }
                if i >= line.len() {
                    return Ok(());
                }
                // Past the delimiter.
                i += 1;
            }
        }
    }
}

fn is_blank(b: u8) -> bool {
    b == b' ' || b == b'\t'
}

/// A field's text: surrounding quotes removed, `""` unescaped. `None` when
/// it is not UTF-8.
pub fn text(field: &[u8]) -> Option<Cow<'_, str>> {
    let s = std::str::from_utf8(field).ok()?;
    match s
        .strip_prefix('"')
        .and_then(|inner| inner.strip_suffix('"'))
    {
        Some(inner) if inner.contains("\"\"") => Some(Cow::Owned(inner.replace("\"\"", "\""))),
        Some(inner) => Some(Cow::Borrowed(inner)),
        None => Some(Cow::Borrowed(s)),
    }
}

/// The number in `field` as f64 (surrounding quotes allowed). Accepts what
/// Rust's `f64::from_str` accepts: `1`, `-2.5e-3`, `.5`, `inf`, `NaN`.
pub fn number_f64(field: &[u8]) -> Option<f64> {
    unquote(field)?.parse().ok()
}

/// The number in `field` rounded once, directly from its decimal text, to
/// f32 (so f32 values written in shortest form come back bit for bit).
pub fn number_f32(field: &[u8]) -> Option<f32> {
    unquote(field)?.parse().ok()
}

fn unquote(field: &[u8]) -> Option<&str> {
    let s = std::str::from_utf8(field).ok()?;
    let s = s
        .strip_prefix('"')
        .and_then(|inner| inner.strip_suffix('"'))
        .map_or(s, str::trim);
    Some(s)
}

/// Guesses the delimiter from the first lines of a file: of tab, `;`, `,`,
/// `|` and whitespace, the one that gives the most lines the first line's
/// number of fields (at least 2), provided that is more than half of them
/// (so one malformed line among the first is reported as such, by number,
/// rather than as an unknown delimiter); ties go to the earlier candidate.
/// `;` comes before `,` because a file that separates with `;` usually does
/// so to write decimal commas (which are then refused with the line named,
/// not misread). `None` when no candidate qualifies; every line having one
/// field (one column, no time) gives `,`.
pub fn sniff(lines: &[&[u8]]) -> Option<Delimiter> {
    let candidates = [b'\t', b';', b',', b'|']
        .map(Delimiter::Byte)
        .into_iter()
        .chain([Delimiter::Whitespace]);
    let mut ranges = Vec::new();
    let mut all_single = true;
    let mut best: Option<(usize, Delimiter)> = None;
    for delim in candidates {
        let mut first = None;
        let mut agree = 0;
        for line in lines {
            let n = match split(line, delim, &mut ranges) {
                Ok(()) => ranges.len(),
                Err(_) => usize::MAX,
            };
            all_single &= n <= 1;
            if *first.get_or_insert(n) == n {
                agree += 1;
            }
        }
        let fields = first.unwrap_or(0);
        if (2..usize::MAX).contains(&fields)
            && 2 * agree > lines.len()
            && best.is_none_or(|(a, _)| agree > a)
        {
            best = Some((agree, delim));
        }
    }
    match best {
        Some((_, d)) => Some(d),
        None => all_single.then_some(Delimiter::Byte(b',')),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(line: &str, delim: Delimiter) -> Vec<String> {
        let mut r = Vec::new();
        split(line.as_bytes(), delim, &mut r).unwrap();
        r.iter()
            .map(|&(a, b)| text(&line.as_bytes()[a..b]).unwrap().into_owned())
            .collect()
    }

    #[test]
    fn splits_quotes_blanks_and_empty_fields() {
        let c = Delimiter::Byte(b',');
        assert_eq!(fields("1, 2 ,3", c), ["1", "2", "3"]);
        assert_eq!(fields("a,,b,", c), ["a", "", "b", ""]);
        assert_eq!(
            fields(r#""x,y", "say ""hi""" ,z"#, c),
            ["x,y", r#"say "hi""#, "z"]
        );
        assert_eq!(fields("", c), [""]);
        assert_eq!(
            fields("  1\t2   3 ", Delimiter::Whitespace),
            ["1", "2", "3"]
        );
        assert_eq!(fields("1\t 2\t3", Delimiter::Byte(b'\t')), ["1", "2", "3"]);
        let mut r = Vec::new();
        assert!(
            split(b"\"abc,1", c, &mut r)
                .unwrap_err()
                .contains("unterminated")
        );
        assert!(
            split(b"\"a\"b,1", c, &mut r)
                .unwrap_err()
                .contains("after the closing")
        );
    }

    #[test]
    fn numbers() {
        assert_eq!(number_f64(b"-2.5e-3"), Some(-2.5e-3));
        assert_eq!(number_f64(b"\" 7 \""), Some(7.0));
        assert!(number_f64(b"NaN").unwrap().is_nan());
        assert_eq!(number_f64(b"1,5"), None);
        assert_eq!(number_f64(b""), None);
        assert_eq!(number_f32(b"0.1"), Some(0.1f32));
    }

    #[test]
    fn sniffs_the_delimiter() {
        let s = |lines: &[&str]| sniff(&lines.iter().map(|l| l.as_bytes()).collect::<Vec<_>>());
        assert_eq!(s(&["t,a,b", "0,1,2"]), Some(Delimiter::Byte(b',')));
        assert_eq!(s(&["t;a;b", "0;1,5;2"]), Some(Delimiter::Byte(b';')));
        assert_eq!(s(&["t\ta", "0\t1"]), Some(Delimiter::Byte(b'\t')));
        assert_eq!(s(&["  0  1.5", "  1 -2"]), Some(Delimiter::Whitespace));
        assert_eq!(s(&["1.5", "2"]), Some(Delimiter::Byte(b',')));
        assert_eq!(s(&["1,2", "1,2,3"]), None);
        assert_eq!(s(&["1,2", "3,4", "5", "6,7"]), Some(Delimiter::Byte(b',')));
        assert_eq!(s(&["1, 2", "3, 4"]), Some(Delimiter::Byte(b',')));
        assert_eq!("\\t".parse(), Ok(Delimiter::Byte(b'\t')));
        assert_eq!(";".parse(), Ok(Delimiter::Byte(b';')));
        assert!("ab".parse::<Delimiter>().is_err());
    }
}
