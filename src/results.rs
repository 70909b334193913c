//! Results of a run: `results.csv` (streamed in whole rows, flushed at least once a simulated
//! second and on every way out that runs code), the progress bar, what the summary and the
//! plots need (gathered row by row, see [`crate::digest`]), and `summary.json` (written
//! atomically into space reserved when the run starts).

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::digest::Digest;
use crate::master::Observer;
use crate::swarm_geometry::GroupReport;

/// Rows are handed to the file at least this often in simulated time (s): a component that
/// crashes the process loses at most this much of the run.
pub const FLUSH_EVERY_S: f64 = 1.0;

/// ... or when this many bytes of whole rows are waiting.
const CHUNK: usize = 1 << 18;

/// `results.csv`, written in whole rows only: the file always ends at the end of a row.
/// results.csv or summary.json that cannot be written: the file, the error, and for the CSV
/// the rows it holds (the sources are shared: the CSV's first error is returned again by every
/// later flush).
#[derive(Debug, Clone, thiserror::Error)]
pub enum ResultsError {
    /// results.csv: a write failed; the file was cut back to its last whole row.
    #[error(
        "{}: cannot write: {source}; {}{}",
        path.display(),
        rows_until.map_or("it holds no row".to_owned(), |t| format!("it holds the rows up to t = {t} s")),
        cut.as_ref().map(|c| format!(" (and cutting off the partial row failed: {c})")).unwrap_or_default()
    )]
    Csv {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Arc<std::io::Error>,
        /// Time of the last row on disk (s), if any.
        rows_until: Option<f64>,
        /// Why cutting off the partial row failed, if it did.
        cut: Option<Arc<std::io::Error>>,
    },
    /// summary.json: the summary cannot be serialised.
    #[error("{}: cannot serialise: {source}", path.display())]
    Serialise {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Arc<serde_json::Error>,
    },
    /// summary.json: a write failed.
    #[error("{}: cannot write: {source}", path.display())]
    Summary {
        /// The file.
        path: PathBuf,
        /// Why.
        source: Arc<std::io::Error>,
    },
}

struct CsvFile {
    path: PathBuf,
    file: File,
    /// Whole rows not yet on disk.
    buf: Vec<u8>,
    /// Bytes on disk (whole rows).
    written: u64,
    /// Time of the last row on disk, and of the last row in `buf`.
    disk_t: Option<f64>,
    buf_t: Option<f64>,
    /// The first write error (later rows are not written after it).
    failed: Option<ResultsError>,
}

impl CsvFile {
    fn create(path: &Path) -> std::io::Result<Self> {
        Ok(CsvFile {
            path: path.to_owned(),
            file: File::create(path)?,
            buf: Vec::with_capacity(CHUNK + 4096),
            written: 0,
            disk_t: None,
            buf_t: None,
            failed: None,
        })
    }

    /// Writes the buffered rows. On an error (a full disk) the file is cut back to its last
    /// whole row, and the error names the file and the rows that are in it.
    fn flush(&mut self) -> Result<(), ResultsError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.buf.is_empty() {
            return Ok(());
        }
        match self.file.write_all(&self.buf) {
            Ok(()) => {
                self.written += self.buf.len() as u64;
                self.buf.clear();
                self.disk_t = self.buf_t;
                Ok(())
            }
            Err(e) => {
                // Truncating needs no space: the rows already on disk stay whole.
                let cut = self
                    .file
                    .set_len(self.written)
                    .and_then(|()| self.file.seek(SeekFrom::Start(self.written)).map(drop));
                let e = ResultsError::Csv {
                    path: self.path.clone(),
                    source: Arc::new(e),
                    rows_until: self.disk_t,
                    cut: cut.err().map(Arc::new),
                };
                self.buf.clear();
                self.failed = Some(e.clone());
                Err(e)
            }
        }
    }
}

impl Drop for CsvFile {
    fn drop(&mut self) {
        // A panic unwinding through the run still leaves the rows it completed.
        let _ = self.flush();
    }
}

/// One field of a CSV record as RFC 4180 writes it: as it is, unless it holds a comma, a double
/// quote or a line break; then in double quotes, its own double quotes doubled. Column names
/// need it: FMI 3.0's array elements are named `g.agent.y[1,2]`, and a header written bare had
/// one field more than its rows.
pub fn csv_field(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\"")).into()
    } else {
        text.into()
    }
}

/// Writes every row to CSV (time first, then the columns, fmpy-style `component.variable`
/// names, quoted as RFC 4180 says: [`csv_field`]) and hands it to the digest, if any; keeps no
/// rows itself.
pub struct Recorder {
    csv: Option<CsvFile>,
    /// The CSV header's column names after `time`.
    pub columns: Vec<String>,
    digest: Option<Digest>,
    bar: Option<ProgressBar>,
    stop: f64,
    rows: u64,
    last_time: Option<f64>,
}

impl Recorder {
    /// `csv`: where to write (None: nowhere); `progress`: show a bar up to `stop`; `digest`:
    /// what the summary and plots gather.
    pub fn new(
        csv: Option<&Path>,
        progress: bool,
        stop: f64,
        digest: Option<Digest>,
    ) -> std::io::Result<Self> {
        let csv = csv.map(CsvFile::create).transpose()?;
        let bar = progress.then(|| {
            let b = ProgressBar::new(1000);
            b.set_style(
                ProgressStyle::with_template("{bar:40} {msg}").expect("the template is valid"),
            );
            b
        });
        Ok(Recorder {
            csv,
            columns: Vec::new(),
            digest,
            bar,
            stop,
            rows: 0,
            last_time: None,
        })
    }

    /// The digest the rows are fed to, if any.
    pub fn digest(&self) -> Option<&Digest> {
        self.digest.as_ref()
    }

    /// Rows taken (the initial one included).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Time of the last row taken.
    pub fn last_time(&self) -> Option<f64> {
        self.last_time
    }

    /// Writes the rows still buffered and closes the bar; the error names results.csv.
    pub fn finish(&mut self) -> Result<(), ResultsError> {
        if let Some(b) = self.bar.take() {
            // Cleared: the summary printed next says where the run ended.
            b.finish_and_clear();
        }
        self.csv.as_mut().map_or(Ok(()), CsvFile::flush)
    }
}

impl Observer for Recorder {
    fn columns(&mut self, names: &[String]) {
        self.columns = names.to_vec();
        if let Some(w) = self.csv.as_mut() {
            w.buf.extend_from_slice(b"time");
            for c in names {
                w.buf.push(b',');
                w.buf.extend_from_slice(csv_field(c).as_bytes());
            }
            w.buf.push(b'\n');
        }
        if let Some(d) = self.digest.as_mut() {
            d.columns(names);
        }
    }

    fn sample(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        if let Some(w) = self.csv.as_mut() {
            // Shortest round-trip formatting: the CSV holds the exact doubles. (zmij, about
            // three times faster than std's; with std's, writing the rows cost a quarter of a
            // perfect-tracking run.)
            let mut num = zmij::Buffer::new();
            w.buf.extend_from_slice(num.format(time).as_bytes());
            for &v in values {
                w.buf.push(b',');
                w.buf.extend_from_slice(num.format(v).as_bytes());
            }
            w.buf.push(b'\n');
            w.buf_t = Some(time);
            let due = match w.disk_t {
                None => true,
                Some(t) => time - t >= FLUSH_EVERY_S * (1.0 - 1e-9) || w.buf.len() >= CHUNK,
            };
            if due {
                w.flush().map_err(std::io::Error::other)?;
            }
        }
        if let Some(d) = self.digest.as_mut() {
            d.row(time, values);
        }
        self.rows += 1;
        self.last_time = Some(time);
        Ok(())
    }

    fn progress(&mut self, time: f64, wall_s: f64) {
        if let Some(b) = &self.bar {
            let frac = (time / self.stop).clamp(0.0, 1.0);
            b.set_position((frac * 1000.0) as u64);
            let rtf = if wall_s > 0.0 { time / wall_s } else { 0.0 };
            b.set_message(format!(
                "t = {time:.1} / {:.1} s, {rtf:.1}x real time",
                self.stop
            ));
        }
    }
}

/// `summary.json`, written atomically: the JSON goes into a temporary file beside it that is
/// then renamed over it, so the file is never empty or cut. The temporary file is made, and
/// filled to `reserve` bytes, when the run starts: a disk that fills up during the run still
/// takes the summary. (A crash of the process leaves the reserve as `.summary.json.partial`;
/// the next run reuses it.)
pub struct SummaryFile {
    path: PathBuf,
    reserved: Option<(PathBuf, File, u64)>,
}

impl SummaryFile {
    /// Sets aside `reserve` bytes in `dir` for the summary (written even when the disk fills).
    pub fn reserve(dir: &Path, reserve: u64) -> Self {
        let tmp = dir.join(".summary.json.partial");
        let reserved = File::create(&tmp)
            .and_then(|mut f| {
                let block = vec![b' '; 1 << 16];
                let mut left = reserve;
                while left > 0 {
                    let n = left.min(block.len() as u64) as usize;
                    f.write_all(&block[..n])?;
                    left -= n as u64;
                }
                Ok(f)
            })
            .map(|f| (tmp.clone(), f, reserve));
        if reserved.is_err() {
            // No reserve (the disk is full already): the summary is written without one.
            let _ = std::fs::remove_file(&tmp);
        }
        SummaryFile {
            path: dir.join("summary.json"),
            reserved: reserved.ok(),
        }
    }

    /// Writes `summary` (JSON); the error names the file.
    pub fn write<T: Serialize>(&mut self, summary: &T) -> Result<(), ResultsError> {
        let mut json = serde_json::to_vec_pretty(summary).map_err(|e| ResultsError::Serialise {
            path: self.path.clone(),
            source: Arc::new(e),
        })?;
        json.push(b'\n');
        let fail = |e: std::io::Error| ResultsError::Summary {
            path: self.path.clone(),
            source: Arc::new(e),
        };
        let (tmp, mut file) = match self.reserved.take() {
            Some((tmp, mut file, size)) if json.len() as u64 <= size => {
                // Over the reserved bytes: no new space is needed.
                let r = file
                    .seek(SeekFrom::Start(0))
                    .and_then(|_| file.write_all(&json))
                    .and_then(|()| file.set_len(json.len() as u64));
                if let Err(e) = r {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(fail(e));
                }
                (tmp, file)
            }
            other => {
                if let Some((tmp, ..)) = other {
                    let _ = std::fs::remove_file(tmp);
                }
                let tmp = self.path.with_file_name(".summary.json.partial");
                let r = File::create(&tmp).and_then(|mut f| f.write_all(&json).map(|()| f));
                match r {
                    Ok(f) => (tmp, f),
                    Err(e) => {
                        let _ = std::fs::remove_file(&tmp);
                        return Err(fail(e));
                    }
                }
            }
        };
        let r = file
            .flush()
            .and_then(|()| std::fs::rename(&tmp, &self.path));
        if let Err(e) = r {
            let _ = std::fs::remove_file(&tmp);
            return Err(fail(e));
        }
        Ok(())
    }
}

impl Drop for SummaryFile {
    fn drop(&mut self) {
        if let Some((tmp, ..)) = self.reserved.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// Its description.
    pub description: String,
    /// Number of agents (scenarios; a generic system file has components instead).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agents: Option<usize>,
    /// Number of components (generic system files).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub components: Option<usize>,
    /// completed, failed or interrupted.
    pub status: String,
    /// The first error (also the first of `errors`): the run's (instance, function, time
    /// and the FMU's last log lines), else results.csv's, else the plots'.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// Every error of the run and of writing its results, first first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<String>,
    /// jacobi, gauss-seidel or step-then-propagate.
    pub coupling: String,
    /// outputs or zero.
    pub initial_inputs: String,
    /// Threads that stepped the vehicles.
    pub threads: usize,
    /// The vehicle model.
    pub vehicles: String,
    /// Positions at the end (m).
    pub final_positions: Vec<[f64; 3]>,
    /// The sources at the end (m).
    pub sources: Vec<[f64; 3]>,
    /// Each agent's distance to its nearest source at the end (m).
    pub distance_to_nearest_source: Vec<f64>,
    /// Per source: the distance from the centroid of the agents nearest to it.
    pub centroid_distance_to_source: Vec<f64>,
    /// Per source: the largest centroid distance over the second half of the scheduled run,
    /// from (start + stop) / 2 on (the moving source of the time-varying scenario: after the
    /// flock has caught up); 0 when the run ended before it.
    pub centroid_distance_max_second_half: Vec<f64>,
    /// Agents per source group (nearest source).
    pub group_sizes: Vec<usize>,
    /// Smallest distance between two agents over the run (m).
    pub min_pairwise_distance: f64,
    /// The same after the first 5 s (m).
    pub min_pairwise_distance_after_5s: f64,
    /// The same after the first 20 s (m).
    pub min_pairwise_distance_after_20s: f64,
    /// The flock's safety distance d_safe (m).
    pub d_safe: f64,
    /// The time some pair spent closer than d_safe (s).
    pub time_below_d_safe_s: f64,
    /// Largest distance of a vehicle from its reference after the first 20 s (m).
    pub max_reference_lag_after_20s: f64,
    /// The time from which every group's centroid stayed within 0.5 m of its source to the
    /// end (s); null when it did not end there.
    pub time_to_0_5m_s: Option<f64>,
    /// Median over the agents of the RMS reference speed |p_ref| over the second half of the
    /// run, from (start + stop) / 2 on (m/s).
    pub median_rms_p_ref_second_half: Option<f64>,
    /// The same of the vehicles' speeds (m/s).
    pub median_rms_speed_second_half: Option<f64>,
    /// The share of the references' samples (every agent at every row) at a speed limit
    /// (|p_ref| at v_max, or |p_ref[3]| at vz_max in 3D); null without a limit.
    pub speed_limit_fraction: Option<f64>,
    /// Connected components of the final proximity graph (links shorter than r).
    pub components_final: usize,
    /// Per source: the group of agents nearest to it at the end.
    pub groups: Vec<GroupReport>,
    /// Algebraic connectivity of the final proximity graph.
    pub lambda2_final: Option<f64>,
    /// Its minimum over the run.
    pub lambda2_min: Option<f64>,
    /// Links of the final proximity graph.
    pub links_final: Option<f64>,
    /// Theorem 2's margin (positive: the condition holds).
    pub theorem2_margin: Option<f64>,
    /// Theorem 2's terms.
    pub theorem2: Option<serde_json::Value>,
    /// The sampled closed loop's spectral radius for both couplings (crate::stability).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled_loop: Option<serde_json::Value>,
    /// Helix: RMS tracking error after the first 10 s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_tracking_error_after_10s: Option<f64>,
    /// Macro steps completed.
    pub steps: u64,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// Part of the wall time spent loading, instantiating and initialising the FMUs.
    pub setup_time_s: f64,
    /// Simulated time per wall-clock time.
    pub real_time_factor: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_file_writes_whole_json_with_or_without_its_reserve_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let files = || {
            let mut v: Vec<String> = std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect();
            v.sort();
            v
        };
        let big: Vec<u32> = (0..1000).collect();
        for (reserve, value) in [(1u64 << 20, vec![1u32, 2]), (16, big)] {
            let mut f = SummaryFile::reserve(dir.path(), reserve);
            assert_eq!(files()[0], ".summary.json.partial");
            let len = std::fs::metadata(dir.path().join(".summary.json.partial"))
                .unwrap()
                .len();
            assert_eq!(len, reserve);
            f.write(&value).unwrap();
            let text = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
            let back: Vec<u32> = serde_json::from_str(&text).unwrap();
            assert_eq!(back, value);
            // Rewritten (the plots failed): no reserve left, a fresh temporary file.
            f.write(&value).unwrap();
            assert_eq!(files(), ["summary.json"]);
        }
        // Never written (a setup error): the reserve goes with it.
        drop(SummaryFile::reserve(dir.path(), 100));
        assert_eq!(files(), ["summary.json"]);
    }

    #[test]
    fn csv_fields_are_quoted_as_rfc_4180_says() {
        assert_eq!(csv_field("flock.agent[1].x[2]"), "flock.agent[1].x[2]");
        assert_eq!(csv_field("g.agent.y[1,2]"), "\"g.agent.y[1,2]\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
        assert_eq!(csv_field("cr\r"), "\"cr\r\"");
        assert_eq!(csv_field(""), "");
    }
}
