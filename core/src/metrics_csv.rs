//! Reading a run's `metrics.csv` (the learner writes it, `broker plot` and the learner's resume
//! read it): a header of column names, then one row of numbers per iteration.

use std::path::Path;

/// A parsed `metrics.csv`: its header and rows (unparsable cells are NaN).
#[derive(Debug, Default, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, one value per column.
    pub rows: Vec<Vec<f64>>,
    /// Lines left out: a different number of cells than the header (a row cut short by a
    /// crash), or a last line without its newline.
    pub malformed: usize,
}

impl Table {
    /// Reads `path` (an empty table when it does not exist).
    pub fn read(path: &Path) -> std::io::Result<Self> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Self::default()),
            Err(e) => return Err(e),
        };
        // A last line without its newline was cut short by a crash.
        let complete = match text.rfind('\n') {
            Some(i) => &text[..=i],
            None => "",
        };
        let mut malformed = usize::from(complete.len() != text.len() && !text[complete.len()..].trim().is_empty());
        let mut lines = complete.lines();
        let header: Vec<String> = lines.next().unwrap_or("").split(',').filter(|s| !s.is_empty()).map(str::to_owned).collect();
        let mut rows = Vec::new();
        for l in lines.filter(|l| !l.is_empty()) {
            let r: Vec<f64> = l.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect();
            if r.len() == header.len() {
                rows.push(r);
            } else {
                malformed += 1;
            }
        }
        Ok(Self { header, rows, malformed })
    }

    /// The values of column `name`.
    #[must_use]
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_and_torn_rows_are_left_out_and_counted() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("metrics.csv");
        std::fs::write(&p, "iteration,env_steps\n1,10\n2\n3,x\n4,40").expect("write");
        let t = Table::read(&p).expect("read");
        assert_eq!(t.column("iteration").expect("column"), [1.0, 3.0]);
        assert!(t.column("env_steps").expect("column")[1].is_nan());
        assert_eq!(t.malformed, 2, "the short row and the torn last line");
        assert!(Table::read(&dir.path().join("none.csv")).expect("missing").rows.is_empty());
    }
}
