//! Writing query rows as CSV or JSON Lines, one row at a time, and ISO-8601 times.

use std::io::Write;

use anyhow::Context;
use sqlx::Row;
use sqlx::sqlite::SqliteRow;

/// The output format of an export.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Comma-separated values with a header row (RFC 4180 quoting, `\n` line ends).
    Csv,
    /// JSON Lines: one JSON object per line, keys in the CSV header's order.
    Json,
}

impl Format {
    /// The file extension: `csv` or `jsonl`.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Json => "jsonl",
        }
    }
}

/// How a selected column is read and written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// An integer.
    Int,
    /// A real number (non-finite values are written as empty / `null`).
    Float,
    /// An integer 0/1 written as `false` / `true`.
    Bool,
    /// Text.
    Text,
    /// Text holding JSON: a string in CSV, the value itself in JSON.
    Json,
    /// Epoch milliseconds, written twice: `{name}_ms` and `{name}_at` (ISO-8601 UTC).
    Time,
}

/// One selected column: its output name and kind. The query selects the columns in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// The header name (for [`Kind::Time`], the stem of the two names).
    pub name: String,
    /// How to read and write it.
    pub kind: Kind,
}

/// A column of a name and a kind.
pub fn col(name: impl Into<String>, kind: Kind) -> Column {
    Column {
        name: name.into(),
        kind,
    }
}

/// A table being written: the header at once, then each row as it comes.
pub struct Table<W: Write> {
    sink: Sink<W>,
    columns: Vec<Column>,
    names: Vec<String>,
    rows: u64,
}

/// Where the rows go: through the `csv` crate's writer, or as JSON Lines.
enum Sink<W: Write> {
    Csv(Box<csv::Writer<W>>),
    Json(W),
}

/// The CSV writer of the exports: RFC 4180 quoting where needed, `\n` line ends.
fn csv_writer<W: Write>(out: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().from_writer(out)
}

impl<W: Write> Table<W> {
    /// Starts a table (writes the CSV header).
    pub fn new(out: W, format: Format, columns: Vec<Column>) -> anyhow::Result<Self> {
        let names: Vec<String> = columns
            .iter()
            .flat_map(|c| match c.kind {
                Kind::Time => vec![format!("{}_ms", c.name), format!("{}_at", c.name)],
                _ => vec![c.name.clone()],
            })
            .collect();
        let sink = match format {
            Format::Csv => {
                let mut w = Box::new(csv_writer(out));
                w.write_record(&names)?;
                Sink::Csv(w)
            }
            Format::Json => Sink::Json(out),
        };
        Ok(Table {
            sink,
            columns,
            names,
            rows: 0,
        })
    }

    /// Writes one row whose columns are those of the table, in order.
    pub fn write_row(&mut self, row: &SqliteRow) -> anyhow::Result<()> {
        anyhow::ensure!(
            row.len() == self.columns.len(),
            "the query selects {} columns for {} in the table",
            row.len(),
            self.columns.len()
        );
        let json = matches!(self.sink, Sink::Json(_));
        // CSV: each field as text, quoted by the writer; JSON: each value encoded.
        let mut fields: Vec<String> = Vec::with_capacity(self.names.len());
        for (i, c) in self.columns.iter().enumerate() {
            let context = || format!("column {}", c.name);
            match c.kind {
                Kind::Int => {
                    let v: Option<i64> = row.try_get_unchecked(i).with_context(context)?;
                    fields.push(v.map_or(null(json), |v| v.to_string()));
                }
                Kind::Float => {
                    let v: Option<f64> = row.try_get_unchecked(i).with_context(context)?;
                    let v = v.filter(|v| v.is_finite());
                    fields.push(v.map_or(null(json), |v| v.to_string()));
                }
                Kind::Bool => {
                    let v: Option<i64> = row.try_get_unchecked(i).with_context(context)?;
                    fields.push(v.map_or(null(json), |v| (v != 0).to_string()));
                }
                Kind::Text => {
                    let v: Option<String> = row.try_get_unchecked(i).with_context(context)?;
                    fields.push(match v {
                        None => null(json),
                        Some(s) if json => serde_json::to_string(&s)?,
                        Some(s) => defuse_formula(&s).into_owned(),
                    });
                }
                Kind::Json => {
                    let v: Option<String> = row.try_get_unchecked(i).with_context(context)?;
                    fields.push(match v {
                        None => null(json),
                        // Parsed, so that a damaged cell cannot break the JSON line.
                        Some(s) if json => serde_json::from_str::<serde_json::Value>(&s)
                            .with_context(|| format!("column {}: stored text is not JSON", c.name))?
                            .to_string(),
                        Some(s) => s,
                    });
                }
                Kind::Time => {
                    let v: Option<i64> = row.try_get_unchecked(i).with_context(context)?;
                    fields.push(v.map_or(null(json), |v| v.to_string()));
                    fields.push(match v {
                        None => null(json),
                        Some(ms) if json => format!("\"{}\"", iso8601(ms)),
                        Some(ms) => iso8601(ms),
                    });
                }
            }
        }
        match &mut self.sink {
            Sink::Csv(w) => w.write_record(&fields)?,
            Sink::Json(out) => {
                let mut line = String::from("{");
                for (k, (name, value)) in self.names.iter().zip(&fields).enumerate() {
                    if k > 0 {
                        line.push(',');
                    }
                    line.push_str(&serde_json::to_string(name)?);
                    line.push(':');
                    line.push_str(value);
                }
                line.push('}');
                writeln!(out, "{line}")?;
            }
        }
        self.rows += 1;
        Ok(())
    }

    /// Flushes the output; returns the number of rows written (the header not counted).
    pub fn finish(self) -> anyhow::Result<u64> {
        match self.sink {
            Sink::Csv(mut w) => w.flush()?,
            Sink::Json(mut out) => out.flush()?,
        }
        Ok(self.rows)
    }
}

/// An absent value: an empty CSV field, or JSON `null`.
fn null(json: bool) -> String {
    if json { "null".into() } else { String::new() }
}

/// Text that a spreadsheet would run as a formula (labels come from entry links, which anyone
/// can write) gets a leading `'`, as OWASP advises for CSV files opened in spreadsheets.
fn defuse_formula(s: &str) -> std::borrow::Cow<'_, str> {
    if s.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{s}").into()
    } else {
        s.into()
    }
}

/// Epoch milliseconds as ISO-8601 UTC with milliseconds: `2026-12-12T09:01:59.310Z`.
pub fn iso8601(ms: i64) -> String {
    const FORMAT: &[time::format_description::BorrowedFormatItem<'_>] = time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z"
    );
    time::OffsetDateTime::from_unix_timestamp_nanos(i128::from(ms) * 1_000_000)
        .ok()
        .and_then(|t| t.format(FORMAT).ok())
        .unwrap_or_else(|| format!("{ms} ms (out of range)"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_convert_to_iso_8601_utc() {
        // Expected values from Python's datetime with timezone.utc.
        let cases = [
            (0, "1970-01-01T00:00:00.000Z"),
            (1_797_066_119_310, "2026-12-12T09:01:59.310Z"),
            (951_868_799_999, "2000-02-29T23:59:59.999Z"),
            (946_598_400_000, "1999-12-31T00:00:00.000Z"),
            (4_107_587_696_789, "2100-03-01T12:34:56.789Z"),
            (-1, "1969-12-31T23:59:59.999Z"),
            (-2_208_988_800_000, "1900-01-01T00:00:00.000Z"),
        ];
        for (ms, iso) in cases {
            assert_eq!(iso8601(ms), iso, "{ms}");
        }
    }

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        let mut w = csv_writer(Vec::new());
        w.write_record(["plain", "a,b", "say \"hi\"", "two\nlines", ""])
            .unwrap();
        w.write_record(["cr\r", "1.5", "[0.1,0.2]", "'=1", "x"])
            .unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(
            text,
            "plain,\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\",\n\"cr\r\",1.5,\"[0.1,0.2]\",'=1,x\n"
        );
        assert_eq!(defuse_formula("=HYPERLINK(1)"), "'=HYPERLINK(1)");
        assert_eq!(defuse_formula("alice"), "alice");
    }
}
