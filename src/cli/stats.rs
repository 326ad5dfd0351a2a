//! `rili stats`: statistics on data the experimenter brings, such as `rili stats wilcoxon`.

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, anyhow, bail};
use serde::Serialize;

use crate::stats::wilcoxon::{self, CONVENTION, EXACT_MAX_N, Wilcoxon, format_p};

/// Options of `rili stats`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// The test to run.
    #[command(subcommand)]
    pub test: Test,
}

/// The tests of `rili stats`.
#[derive(Debug, clap::Subcommand)]
pub enum Test {
    /// Wilcoxon signed-rank test on paired columns x and y (SciPy's defaults, two-sided).
    Wilcoxon(WilcoxonOpts),
    /// The paper's PAC-Bayes bound on a frozen agent's expected cost over a population.
    Bound(BoundOpts),
}

/// Options of `rili stats bound`.
#[derive(Debug, clap::Args)]
pub struct BoundOpts {
    /// The mean normalised cost measured with the N partners, in [0, 1].
    #[arg(long, allow_negative_numbers = true, value_parser = super::probability)]
    pub cost: f64,
    /// The KL divergence between the latent posterior and its prior (at least 0).
    #[arg(long, allow_negative_numbers = true, value_parser = non_negative)]
    pub kl: f64,
    /// The partners the cost was measured with (at least 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub n: u64,
    /// The bound holds with probability at least 1 − δ; δ in (0, 1).
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true, value_parser = open_unit)]
    pub delta: f64,
    /// Print one JSON object instead of a line.
    #[arg(long)]
    pub json: bool,
}

fn non_negative(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} is negative"))
    }
}

fn open_unit(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v < 1.0 {
        Ok(v)
    } else {
        Err(format!("{v} is outside (0, 1)"))
    }
}

fn run_bound(opts: BoundOpts) -> anyhow::Result<()> {
    let bound = crate::stats::bound::pac_bayes_bound(opts.cost, opts.kl, opts.n as f64, opts.delta);
    if opts.json {
        let json = serde_json::json!({
            "cost": opts.cost, "kl": opts.kl, "n": opts.n, "delta": opts.delta, "bound": bound,
        });
        println!("{json}");
    } else {
        println!(
            "With probability at least {}, the expected cost over the population is at most {bound:.4} \
             (measured {} over {} partners, KL {}).",
            1.0 - opts.delta,
            opts.cost,
            opts.n,
            opts.kl
        );
    }
    Ok(())
}

/// Options of `rili stats wilcoxon`.
#[derive(Debug, clap::Args)]
pub struct WilcoxonOpts {
    /// CSV file whose header names numeric columns `x` and `y`, one pair a row; other columns
    /// are ignored.
    pub file: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the chosen test.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    match opts.test {
        Test::Wilcoxon(opts) => run_wilcoxon(opts),
        Test::Bound(opts) => run_bound(opts),
    }
}

/// The JSON output: the result's fields and the convention they follow.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    result: &'a Wilcoxon,
    convention: &'static str,
}

fn run_wilcoxon(opts: WilcoxonOpts) -> anyhow::Result<()> {
    let path = opts.file.display();
    let text = fs::read_to_string(&opts.file).with_context(|| format!("cannot read {path}"))?;
    let (x, y) = read_pairs(&text).map_err(|e| anyhow!("{path}: {e}"))?;
    let result = wilcoxon::wilcoxon(&x, &y).map_err(|e| anyhow!("{path}: {e}"))?;
    if opts.json {
        let report = Report {
            result: &result,
            convention: CONVENTION,
        };
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    let p_exact = match result.p_exact {
        Some(p) => format_p(p),
        None => format!("n/a (ties/zeros or n > {EXACT_MAX_N})"),
    };
    println!(
        "Wilcoxon signed-rank test, {path}: {} pairs, {} zero differences dropped",
        x.len(),
        x.len() - result.n
    );
    let rows = [
        ("n", result.n.to_string()),
        ("W+", result.w_plus.to_string()),
        ("W-", result.w_minus.to_string()),
        ("statistic", result.statistic.to_string()),
        ("Z", format!("{:.4}", result.z)),
        ("p approximate", format_p(result.p_approx)),
        ("p exact", p_exact),
        ("r", format!("{:.4}", result.effect_size_r)),
    ];
    for (name, value) in rows {
        println!("  {name:<14} {value}");
    }
    println!("{CONVENTION}");
    Ok(())
}

/// The `x` and `y` columns of a CSV text with a header row; blank lines are skipped.
fn read_pairs(text: &str) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        bail!("the file is empty; expected a header row naming columns x and y");
    };
    let header = split_record(header).map_err(|e| anyhow!("header: {e}"))?;
    let column = |name: &str| -> anyhow::Result<usize> {
        let mut found = header.iter().enumerate().filter(|(_, h)| h.trim() == name);
        match (found.next(), found.next()) {
            (Some((i, _)), None) => Ok(i),
            (Some(_), Some(_)) => bail!("the header has more than one column named {name}"),
            (None, _) => bail!(
                "no column named {name} in the header (it has: {})",
                header.join(", ")
            ),
        }
    };
    let (ix, iy) = (column("x")?, column("y")?);

    let (mut x, mut y) = (Vec::new(), Vec::new());
    let mut row = 0;
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        row += 1;
        let at = format!("row {row} (line {})", i + 1);
        let fields = split_record(line).map_err(|e| anyhow!("{at}: {e}"))?;
        for (index, name, out) in [(ix, "x", &mut x), (iy, "y", &mut y)] {
            let Some(cell) = fields.get(index) else {
                bail!(
                    "{at}: no value in column {name} (the row has {} fields)",
                    fields.len()
                );
            };
            let cell = cell.trim();
            let value: f64 = cell
                .parse()
                .map_err(|_| anyhow!("{at}, column {name}: {cell:?} is not a number"))?;
            if !value.is_finite() {
                bail!("{at}, column {name}: {cell:?} is not a finite number");
            }
            out.push(value);
        }
    }
    Ok((x, y))
}

/// The fields of one CSV line: commas separate, double quotes quote, `""` is a quote inside.
fn split_record(line: &str) -> Result<Vec<String>, &'static str> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            ('"', false) if field.trim().is_empty() => {
                field.clear();
                quoted = true;
            }
            (',', false) => fields.push(std::mem::take(&mut field)),
            _ => field.push(c),
        }
    }
    if quoted {
        return Err("a quoted field is not closed (quoted line breaks are not supported)");
    }
    fields.push(field);
    Ok(fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_found_by_name_and_others_ignored() {
        let text = "\u{feff}id,y,note,x\r\n1,2.5,\"a, b\",3\n\n2,-1,,0.5\n";
        let (x, y) = read_pairs(text).unwrap();
        assert_eq!((x, y), (vec![3.0, 0.5], vec![2.5, -1.0]));
    }

    #[test]
    fn quoted_fields_may_hold_commas_and_quotes() {
        let fields = split_record(r#"1,"say ""hi"", then go",3"#).unwrap();
        assert_eq!(fields, ["1", r#"say "hi", then go"#, "3"]);
        assert!(split_record(r#"1,"open"#).is_err());
    }

    #[test]
    fn a_bad_cell_names_its_row_and_column() {
        let err = read_pairs("x,y\n1,2\n3,abc\n").unwrap_err().to_string();
        assert_eq!(err, r#"row 2 (line 3), column y: "abc" is not a number"#);
        let err = read_pairs("x,y\n1,2\nNaN,1\n").unwrap_err().to_string();
        assert!(err.contains("row 2 (line 3), column x"), "{err}");
        let err = read_pairs("x,y\n1\n").unwrap_err().to_string();
        assert!(
            err.contains("row 1 (line 2): no value in column y"),
            "{err}"
        );
    }
}
