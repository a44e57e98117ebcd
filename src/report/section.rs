//! The elements a self-contained report section is built from (the Sobol and subset
//! sections): headings, paragraphs, notes, tables and figure references. A report maps them
//! onto its own document blocks in one place (`report::study`).

/// One element of a section.
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    /// Heading level, text, anchor id.
    Heading(u8, String, String),
    Para(String),
    /// A highlighted remark.
    Note(String),
    Table {
        head: Vec<String>,
        rows: Vec<Vec<String>>,
    },
    /// A figure by stem (`figures/{stem}.png|svg`).
    Figure(String),
}
