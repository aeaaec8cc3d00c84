//! Diagnostics: what went wrong, where (file:line:col with the text underlined), and what
//! would have been accepted. Collected, not first-fail; rendered with miette.

use super::source::{SourceMap, Span};
use std::fmt::Write as _;

/// How bad a diagnostic is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

/// One problem found in a deck.
#[derive(Clone, Debug)]
pub struct Diagnostic {
    pub severity: Severity,
    pub message: String,
    /// The primary location (underlined) and its label text; `None` for deck-wide problems.
    pub primary: Option<(Span, String)>,
    /// Further related locations.
    pub secondary: Vec<(Span, String)>,
    /// What would be accepted, in plain words.
    pub help: Option<String>,
}

impl Diagnostic {
    pub fn error(message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Error,
            message: message.into(),
            primary: None,
            secondary: Vec::new(),
            help: None,
        }
    }
    pub fn warning(message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(message)
        }
    }
    /// Set the primary (underlined) span.
    pub fn at(mut self, span: Span, label: impl Into<String>) -> Self {
        self.primary = Some((span, label.into()));
        self
    }
    pub fn also(mut self, span: Span, label: impl Into<String>) -> Self {
        self.secondary.push((span, label.into()));
        self
    }
    pub fn help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// `file:line:col` of the primary span, if any.
    pub fn location(&self, sources: &SourceMap) -> Option<String> {
        self.primary.as_ref().map(|(s, _)| sources.locate(*s))
    }

    /// Render as text: a `file:line:col: error: message` header, then the underlined snippet.
    pub fn render(&self, sources: &SourceMap, color: bool) -> String {
        let kind = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let mut out = String::new();
        match self.location(sources) {
            Some(loc) => {
                let _ = writeln!(out, "{loc}: {kind}: {}", self.message);
            }
            None => {
                let _ = writeln!(out, "{kind}: {}", self.message);
            }
        }
        if let Some((span, label)) = &self.primary {
            let file = sources.get(span.file);
            let mut labels = vec![miette::LabeledSpan::new_primary_with_span(
                Some(label.clone()),
                (span.start, span.end.saturating_sub(span.start)),
            )];
            let mut notes = Vec::new();
            for (s, l) in &self.secondary {
                if s.file == span.file {
                    labels.push(miette::LabeledSpan::new_with_span(
                        Some(l.clone()),
                        (s.start, s.end.saturating_sub(s.start)),
                    ));
                } else {
                    notes.push(format!("{}: {l}", sources.locate(*s)));
                }
            }
            let report = Snippet {
                message: self.message.clone(),
                severity: self.severity,
                help: self.help.clone(),
                labels,
                src: miette::NamedSource::new(file.name.clone(), file.text.clone()),
            };
            let handler = if color {
                miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode())
            } else {
                miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
            };
            let mut snippet = String::new();
            if handler.render_report(&mut snippet, &report).is_ok() {
                // The header line above already names the message; keep miette's snippet only.
                let body: Vec<&str> = snippet.lines().skip(1).collect();
                out.push_str(&body.join("\n"));
                out.push('\n');
            }
            for n in notes {
                let _ = writeln!(out, "  note: {n}");
            }
        } else if let Some(h) = &self.help {
            let _ = writeln!(out, "  help: {h}");
        }
        out
    }
}

#[derive(Debug)]
struct Snippet {
    message: String,
    severity: Severity,
    help: Option<String>,
    labels: Vec<miette::LabeledSpan>,
    src: miette::NamedSource<String>,
}

impl std::fmt::Display for Snippet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}
impl std::error::Error for Snippet {}
impl miette::Diagnostic for Snippet {
    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }
    fn help<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        self.help
            .as_ref()
            .map(|h| Box::new(h) as Box<dyn std::fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.src)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        Some(Box::new(self.labels.iter().cloned()))
    }
}

/// Many diagnostics, in the order found.
#[derive(Clone, Debug, Default)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    pub fn push(&mut self, d: Diagnostic) {
        self.0.push(d);
    }
    pub fn has_errors(&self) -> bool {
        self.0.iter().any(Diagnostic::is_error)
    }
    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.0.iter().filter(|d| d.is_error())
    }
    pub fn extend(&mut self, other: Diagnostics) {
        self.0.extend(other.0);
    }
    pub fn render(&self, sources: &SourceMap, color: bool) -> String {
        self.0
            .iter()
            .map(|d| d.render(sources, color))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl From<Diagnostic> for Diagnostics {
    fn from(d: Diagnostic) -> Self {
        Diagnostics(vec![d])
    }
}

/// The closest candidate to `word` by edit distance, if close enough to be a likely typo.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        let d = levenshtein(&word.to_lowercase(), &c.to_lowercase());
        let limit = (c.chars().count().max(word.chars().count()) / 3).max(1);
        if d <= limit && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn suggests_close_names_only() {
        assert_eq!(did_you_mean("stel", ["steel", "acrylic"]), Some("steel"));
        assert_eq!(did_you_mean("wal", ["wall", "insert"]), Some("wall"));
        assert_eq!(did_you_mean("xyzzy", ["wall", "insert"]), None);
    }
}
