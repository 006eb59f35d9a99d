//! Observers: they sample the units during a run and write results. The master never writes
//! files itself.
//! - [`TimeSeriesRecorder`]: samples chosen variables into columns, writes `results.csv`.
//! - [`FlipSummary`]: the perching-flip summary (`summary.json`).
//!
//! Figures of what they recorded are drawn by [`crate::figures`].

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::fmi2::model_description::{Causality, VariableType};
use crate::master::Observer;
use crate::system::resolve_variable;
use crate::unit::SimulationUnit;
use harpoon_interface::{controller, plant};

/// One recorded column.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    /// Real, Integer or Boolean values (Booleans as 0/1).
    Numeric(Vec<f64>),
    /// String values.
    Text(Vec<String>),
}

/// A recorded variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Header name (`unit.variable` or `variable`).
    pub name: String,
    /// Unit index.
    pub unit: usize,
    /// Value reference.
    pub vr: u32,
    /// Variable name.
    pub variable: String,
    /// Type.
    pub kind: VariableType,
    /// Samples.
    pub data: ColumnData,
}

/// Samples variables at every communication point: streams every row to a CSV file as it is
/// taken ([`TimeSeriesRecorder::stream_to`]) and keeps a bounded, evenly decimated copy in
/// memory for plots and callers: at most [`TimeSeriesRecorder::RETAINED`] samples, every
/// `stride`-th one (the stride doubles each time the copy fills), so memory does not grow with
/// the length of a run.
#[derive(Debug, Default)]
pub struct TimeSeriesRecorder {
    /// Retained sample times.
    pub time: Vec<f64>,
    /// Columns (retained samples).
    pub columns: Vec<Column>,
    /// Real columns read in one `get_real` per unit: (unit, vrs, column indices, buffer).
    real_groups: Vec<RealGroup>,
    /// Boolean columns read in one `get_boolean` per unit.
    boolean_groups: Vec<Group<bool>>,
    /// Integer columns read in one `get_integer` per unit.
    integer_groups: Vec<Group<i32>>,
    /// The indices of the text columns (each read by its own `get_string`).
    text_columns: Vec<usize>,
    /// Samples taken so far.
    taken: u64,
    /// One retained sample every `stride` taken.
    stride: u64,
    /// The CSV file rows are written to, if any.
    sink: Option<CsvSink>,
    /// Samples the run is expected to take ([`TimeSeriesRecorder::reserve`]).
    expected: Option<u64>,
    /// The current row's values, in column order.
    row: Vec<f64>,
    row_text: Vec<String>,
}

/// How a column's values are written.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cell {
    /// Shortest round-trip text ([`write_real`]).
    Real,
    /// An integer (Integer, Boolean 0/1).
    Integer,
    /// A CSV-quoted string (the next of the batch's texts).
    Text,
}

/// Rows handed to the writer thread: per row the time and then one value per column (a text
/// column's value is a placeholder; its text is the next of `texts`).
#[derive(Debug, Default)]
struct RowBatch {
    values: Vec<f64>,
    texts: Vec<String>,
    /// The run is expected to end before another full batch: the writer then waits for the
    /// rest by spinning ([`CsvSink::SPIN`]) instead of sleeping, so that the run's end does not
    /// wait for the writer thread to be woken.
    ends_soon: bool,
}

/// The results file, written by a thread of its own: the stepping loop only copies each
/// row's values into a batch ([`CsvSink::ROWS_PER_BATCH`] rows) and hands full batches over
/// through a bounded channel (at most [`CsvSink::BATCHES_IN_FLIGHT`] waiting, so memory is
/// bounded and a slow disk slows the loop instead of filling memory); the thread formats and
/// writes them in order. The first I/O error ends the thread and is reported, with the path,
/// by the next row handed over or by [`CsvSink::close`]; every row before it is in the file.
/// On more than one processor the writer looks for batches on its own ([`poll`]) instead of
/// sleeping until one is handed over, so the loop wakes it only when the channel is full and at
/// the end. Near a run's known end ([`TimeSeriesRecorder::reserve`]) the writer waits for the
/// last rows, and `close` for the writer, by spinning up to [`CsvSink::SPIN`] before sleeping:
/// the two wake-ups of sleeping threads the end waited for (the writer's, then the loop's) took
/// 0.02-0.03 ms of a 1.2 ms flip (BENCHMARKS.md).
#[derive(Debug)]
struct CsvSink {
    path: std::path::PathBuf,
    batch: RowBatch,
    /// Values per row: 1 + the columns.
    width: usize,
    tx: Option<std::sync::mpsc::SyncSender<RowBatch>>,
    /// Rows handed over so far, and the rows the run is expected to hand over in all
    /// ([`TimeSeriesRecorder::reserve`]), if known.
    rows_sent: u64,
    rows_expected: Option<u64>,
    /// Whether the machine has more than one processor: then waits at the run's end spin first
    /// (on one, a spinning thread would take the processor from the thread it waits for), and
    /// the writer thread polls for batches ([`write_batches`]) instead of being woken for each.
    spin: bool,
    /// The writer's result, sent once the file is written and closed.
    done: Option<std::sync::mpsc::Receiver<std::io::Result<()>>>,
    /// The writer thread, joined on drop (its exit need not hold up the run's end).
    writer: Option<std::thread::JoinHandle<()>>,
}

impl CsvSink {
    /// Rows per batch handed to the writer thread.
    const ROWS_PER_BATCH: usize = 16;
    /// Full batches that may wait for the writer thread.
    const BATCHES_IN_FLIGHT: usize = 32;
    /// How long a wait at the run's end spins before it sleeps (then the run is not ending
    /// soon after all, or the disk is slow).
    const SPIN: std::time::Duration = std::time::Duration::from_millis(1);
    /// How long the writer first waits between looks for a batch while the run goes on
    /// (more than one processor); each look that finds none doubles it, up to
    /// [`CsvSink::POLL_MAX`], and a batch found resets it.
    const POLL: std::time::Duration = std::time::Duration::from_micros(100);
    /// The longest wait between the writer's looks (a slow run, e.g. HIL in real time).
    const POLL_MAX: std::time::Duration = std::time::Duration::from_millis(5);

    /// Starts the writer thread on `out` (the header already written).
    fn start(
        path: &Path,
        mut out: std::io::BufWriter<std::fs::File>,
        cells: Vec<Cell>,
    ) -> Result<CsvSink> {
        let width = cells.len() + 1;
        let (tx, rx) = std::sync::mpsc::sync_channel::<RowBatch>(Self::BATCHES_IN_FLIGHT);
        let (done_tx, done) = std::sync::mpsc::sync_channel(1);
        let spin = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
        let writer = std::thread::Builder::new()
            .name("results.csv".into())
            .spawn(move || {
                let written = write_batches(rx, &mut out, &cells, spin);
                // The file is closed before the result is reported.
                drop(out);
                let _ = done_tx.send(written);
            })
            .map_err(|e| Error::output(path, e))?;
        Ok(CsvSink {
            path: path.to_path_buf(),
            batch: RowBatch {
                values: Vec::with_capacity(Self::ROWS_PER_BATCH * width),
                ..RowBatch::default()
            },
            width,
            tx: Some(tx),
            rows_sent: 0,
            rows_expected: None,
            spin,
            done: Some(done),
            writer: Some(writer),
        })
    }

    /// Hands the current batch to the writer thread; an error if the thread has stopped on
    /// one (the rows before it are written).
    fn send(&mut self) -> Result<()> {
        let mut full = std::mem::replace(
            &mut self.batch,
            RowBatch {
                values: Vec::with_capacity(Self::ROWS_PER_BATCH * self.width),
                ..RowBatch::default()
            },
        );
        self.rows_sent += (full.values.len() / self.width) as u64;
        full.ends_soon = self.ends_soon();
        let wake = full.ends_soon;
        let Some(tx) = self.tx.as_ref() else {
            return self.close();
        };
        let sent = match tx.try_send(full) {
            Ok(()) => true,
            Err(std::sync::mpsc::TrySendError::Full(full)) => {
                self.wake_writer();
                tx.send(full).is_ok()
            }
            Err(std::sync::mpsc::TrySendError::Disconnected(_)) => false,
        };
        if !sent {
            return self.close();
        }
        if wake {
            self.wake_writer();
        }
        Ok(())
    }

    /// Wakes the writer thread from its wait between looks for a batch (or lets its next wait
    /// return at once).
    fn wake_writer(&self) {
        if let Some(w) = self.writer.as_ref() {
            w.thread().unpark();
        }
    }

    /// Whether the run is expected to end before another full batch (after the rows sent):
    /// fewer than [`CsvSink::ROWS_PER_BATCH`] rows are still to come, and waits spin.
    fn ends_soon(&self) -> bool {
        self.spin
            && self.rows_expected.is_some_and(|n| {
                self.rows_sent <= n && n - self.rows_sent < Self::ROWS_PER_BATCH as u64
            })
    }

    /// Hands over the last rows, waits for the writer thread to write, flush and close the
    /// file, and reports its first I/O error. Idempotent.
    fn close(&mut self) -> Result<()> {
        if let Some(tx) = self.tx.take() {
            if !self.batch.values.is_empty() {
                let mut last = std::mem::take(&mut self.batch);
                // The writer waits for the hang-up next.
                last.ends_soon = self.spin;
                // A refused batch means the thread stopped on an error, reported below.
                let _ = tx.send(last);
            }
            // Dropping `tx` ends the writer's loop.
        }
        self.wake_writer();
        let spin = self.spin;
        match self.done.take().map(|done| receive(&done, spin)) {
            None | Some(Ok(Ok(()))) => Ok(()),
            Some(Ok(Err(e))) => Err(Error::output(&self.path, e)),
            Some(Err(_)) => Err(Error::output(
                &self.path,
                std::io::Error::other("the results writer thread panicked"),
            )),
        }
    }
}

/// The writer thread's work: formats each batch's rows ([`write_real`], [`write_integer`], a
/// CSV field per text) in order and writes them to `out`, until the sender hangs up; then
/// flushes. With `poll_for_batches` (more than one processor) it looks for batches between waits
/// of its own ([`poll`]), so that handing one over never wakes it; after a batch marked
/// `ends_soon` it waits for the next by spinning first ([`receive`]). Stops at the first I/O
/// error (`rx` is dropped with it, so the stepping loop's next batch is refused).
fn write_batches(
    rx: std::sync::mpsc::Receiver<RowBatch>,
    out: &mut std::io::BufWriter<std::fs::File>,
    cells: &[Cell],
    poll_for_batches: bool,
) -> std::io::Result<()> {
    let width = cells.len() + 1;
    let mut line = Vec::with_capacity(64 * width);
    let mut ends_soon = false;
    let next = |ends_soon: bool| {
        if poll_for_batches && !ends_soon {
            poll(&rx, CsvSink::POLL, CsvSink::POLL_MAX)
        } else {
            receive(&rx, ends_soon)
        }
    };
    while let Ok(batch) = next(ends_soon) {
        ends_soon = batch.ends_soon;
        let mut texts = batch.texts.iter();
        for row in batch.values.chunks_exact(width) {
            line.clear();
            write_real(&mut line, row[0]);
            for (&cell, &x) in cells.iter().zip(&row[1..]) {
                line.push(b',');
                match cell {
                    Cell::Real => write_real(&mut line, x),
                    Cell::Integer => write_integer(&mut line, x as i64),
                    Cell::Text => push_csv_field(&mut line, texts.next().map_or("", |s| s)),
                }
            }
            line.push(b'\n');
            out.write_all(&line)?;
        }
    }
    out.flush()
}

/// The next message of `rx`, spinning up to [`CsvSink::SPIN`] first if `spin` (then sleeping
/// until it comes); an error once the sender has hung up.
fn receive<T>(
    rx: &std::sync::mpsc::Receiver<T>,
    spin: bool,
) -> std::result::Result<T, std::sync::mpsc::RecvError> {
    use std::sync::mpsc::TryRecvError;
    if spin {
        let start = std::time::Instant::now();
        loop {
            match rx.try_recv() {
                Ok(x) => return Ok(x),
                Err(TryRecvError::Disconnected) => return Err(std::sync::mpsc::RecvError),
                Err(TryRecvError::Empty) if start.elapsed() < CsvSink::SPIN => {
                    std::hint::spin_loop()
                }
                Err(TryRecvError::Empty) => break,
            }
        }
    }
    rx.recv()
}

/// The next message of `rx`, looked for after waits of `first`, doubling up to `longest`
/// (parked: [`std::thread::Thread::unpark`] ends a wait early); an error once the sender has
/// hung up. The sender's `send` finds no thread blocked on the channel and wakes none: on the
/// 2-core VM, waking the blocked writer for each batch cost the stepping loop 0.03-0.04 ms of
/// a 1.2 ms flip (BENCHMARKS.md), the wake-up's inter-processor interrupt.
fn poll<T>(
    rx: &std::sync::mpsc::Receiver<T>,
    first: std::time::Duration,
    longest: std::time::Duration,
) -> std::result::Result<T, std::sync::mpsc::RecvError> {
    use std::sync::mpsc::TryRecvError;
    let mut wait = first;
    loop {
        match rx.try_recv() {
            Ok(x) => return Ok(x),
            Err(TryRecvError::Disconnected) => return Err(std::sync::mpsc::RecvError),
            Err(TryRecvError::Empty) => {
                std::thread::park_timeout(wait);
                wait = (2 * wait).min(longest);
            }
        }
    }
}

impl Drop for CsvSink {
    /// Writes what was recorded (a run that ended in an error keeps its rows); an I/O error
    /// cannot be reported here: [`TimeSeriesRecorder::finish`] reports it. Joins the writer
    /// thread.
    fn drop(&mut self) {
        let _ = self.close();
        if let Some(writer) = self.writer.take() {
            let _ = writer.join();
        }
    }
}

/// Real columns of one unit: (unit, value references, column indices, read buffer).
type RealGroup = (usize, Vec<u32>, Vec<usize>, Vec<f64>);

/// Columns of one type of one unit, read in one call: (unit, value references, column
/// indices, read buffer).
type Group<T> = (usize, Vec<u32>, Vec<usize>, Vec<T>);

/// The columns of type `kind` grouped by unit, in column order.
fn groups<T: Clone + Default>(columns: &[Column], kind: VariableType) -> Vec<Group<T>> {
    let mut groups: Vec<Group<T>> = Vec::new();
    for (i, c) in columns.iter().enumerate() {
        if c.kind != kind || !matches!(c.data, ColumnData::Numeric(_)) {
            continue;
        }
        match groups.iter_mut().find(|g| g.0 == c.unit) {
            Some(g) => {
                g.1.push(c.vr);
                g.2.push(i);
                g.3.push(T::default());
            }
            None => groups.push((c.unit, vec![c.vr], vec![i], vec![T::default()])),
        }
    }
    groups
}

impl TimeSeriesRecorder {
    /// Samples kept in memory at most (per column).
    pub const RETAINED: usize = 20_000;

    /// Records `specs` (`unit.variable` or `unit.*` for all its outputs); empty: all outputs of
    /// all units. With `qualify` false the headers omit the unit name (single-FMU runs).
    pub fn new(
        units: &[Box<dyn SimulationUnit>],
        specs: &[String],
        qualify: bool,
    ) -> Result<TimeSeriesRecorder> {
        let mut picks: Vec<(usize, usize)> = Vec::new();
        let all_outputs = |u: usize, picks: &mut Vec<(usize, usize)>| {
            for (i, v) in units[u].variables().iter().enumerate() {
                if v.causality == Causality::Output {
                    picks.push((u, i));
                }
            }
        };
        if specs.is_empty() {
            for u in 0..units.len() {
                all_outputs(u, &mut picks);
            }
        }
        for s in specs {
            let (unit, var) = crate::system::split_qualified(s).ok_or_else(|| {
                Error::Usage(format!("recorded variable '{s}' is not 'unit.variable'"))
            })?;
            if var == "*" {
                let (u, _) = match units.iter().position(|x| x.name() == unit) {
                    Some(u) => (u, ()),
                    None => return Err(resolve_variable(units, &unit, "*").unwrap_err()),
                };
                all_outputs(u, &mut picks);
            } else {
                picks.push(resolve_variable(units, &unit, &var)?);
            }
        }
        let mut seen = std::collections::HashSet::new();
        picks.retain(|p| seen.insert(*p));
        let columns: Vec<Column> = picks
            .into_iter()
            .map(|(u, i)| {
                let v = &units[u].variables()[i];
                Column {
                    name: if qualify {
                        format!("{}.{}", units[u].name(), v.name)
                    } else {
                        v.name.clone()
                    },
                    unit: u,
                    vr: v.vr,
                    variable: v.name.clone(),
                    kind: v.kind.access_type(),
                    data: if v.kind == VariableType::String {
                        ColumnData::Text(Vec::new())
                    } else {
                        ColumnData::Numeric(Vec::new())
                    },
                }
            })
            .collect();
        let mut real_groups: Vec<RealGroup> = Vec::new();
        for (i, c) in columns.iter().enumerate() {
            if c.kind != VariableType::Real {
                continue;
            }
            match real_groups.iter_mut().find(|g| g.0 == c.unit) {
                Some(g) => {
                    g.1.push(c.vr);
                    g.2.push(i);
                    g.3.push(0.0);
                }
                None => real_groups.push((c.unit, vec![c.vr], vec![i], vec![0.0])),
            }
        }
        let n = columns.len();
        let text_columns = (0..n)
            .filter(|&k| matches!(columns[k].data, ColumnData::Text(_)))
            .collect();
        let boolean_groups = groups(&columns, VariableType::Boolean);
        let integer_groups = groups(&columns, VariableType::Integer);
        Ok(TimeSeriesRecorder {
            time: Vec::new(),
            columns,
            real_groups,
            boolean_groups,
            integer_groups,
            text_columns,
            taken: 0,
            stride: 1,
            sink: None,
            expected: None,
            row: vec![0.0; n],
            row_text: vec![String::new(); n],
        })
    }

    /// Writes every sample from now on to the CSV file `path` (first column `time`, then one per
    /// recorded variable; Booleans 0/1, reals in shortest round-trip form), created now: an
    /// unwritable path fails before the run starts.
    pub fn stream_to(&mut self, path: &Path) -> Result<()> {
        // A new file replaces an old regular file instead of the old one being truncated: ext4
        // starts the writeback of a file truncated and rewritten when it is closed
        // (`auto_da_alloc`), which the end of the run would wait for (0.1 ms of a 1.3 ms flip).
        // Anything else (a symbolic link, a device such as /dev/stdout, a read-only file) is
        // opened as before. If the old file cannot be removed, creating the new one says why.
        if std::fs::symlink_metadata(path)
            .is_ok_and(|m| m.file_type().is_file() && !m.permissions().readonly())
        {
            let _ = std::fs::remove_file(path);
        }
        let file = std::fs::File::create(path).map_err(|e| Error::Output {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        let mut out = std::io::BufWriter::new(file);
        let mut header = String::from("time");
        for c in &self.columns {
            header.push(',');
            header.push_str(&csv_field(&c.name));
        }
        writeln!(out, "{header}").map_err(|e| Error::output(path, e))?;
        let cells = self
            .columns
            .iter()
            .map(|c| match (&c.data, c.kind) {
                (ColumnData::Text(_), _) => Cell::Text,
                (_, VariableType::Real) => Cell::Real,
                _ => Cell::Integer,
            })
            .collect();
        self.sink = Some(CsvSink::start(path, out, cells)?);
        self.expect_rows();
        Ok(())
    }

    /// Reserves the retained copy for `samples` samples (at most [`Self::RETAINED`]), so that
    /// a run of known length does not grow it while it steps, and tells the results file's
    /// writer when the run will end (its waits for the last rows then spin instead of
    /// sleeping: the run's end does not wait for a thread to be woken).
    pub fn reserve(&mut self, samples: u64) {
        self.expected = Some(samples);
        self.expect_rows();
        let n = samples.min(Self::RETAINED as u64) as usize;
        let n = n.saturating_sub(self.time.len());
        self.time.reserve(n);
        for c in &mut self.columns {
            match &mut c.data {
                ColumnData::Numeric(v) => v.reserve(n),
                ColumnData::Text(v) => v.reserve(n),
            }
        }
    }

    /// Tells the sink how many rows it is expected to be handed in all: those handed over or
    /// batched so far and the samples still to come.
    fn expect_rows(&mut self) {
        if let Some(sink) = self.sink.as_mut() {
            let so_far = sink.rows_sent + (sink.batch.values.len() / sink.width) as u64;
            sink.rows_expected = self
                .expected
                .map(|n| n.saturating_sub(self.taken).saturating_add(so_far));
        }
    }

    /// Writes the last rows and flushes the CSV file, waiting for its writer thread; reports
    /// the first I/O error. Also done on drop, where an error cannot be reported.
    pub fn finish(&mut self) -> Result<()> {
        match self.sink.as_mut() {
            Some(s) => s.close(),
            None => Ok(()),
        }
    }

    /// Samples taken (rows written).
    pub fn samples_taken(&self) -> u64 {
        self.taken
    }

    /// The retained numeric samples of a column by header name.
    pub fn numeric(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .and_then(|c| match &c.data {
                ColumnData::Numeric(v) => Some(v.as_slice()),
                ColumnData::Text(_) => None,
            })
    }

    /// Hands the current row to the sink's writer thread (formatted there).
    fn write_row(&mut self, t: f64) -> Result<()> {
        let Some(sink) = self.sink.as_mut() else {
            return Ok(());
        };
        sink.batch.values.push(t);
        sink.batch.values.extend_from_slice(&self.row);
        for &k in &self.text_columns {
            sink.batch.texts.push(self.row_text[k].clone());
        }
        if sink.batch.values.len() >= CsvSink::ROWS_PER_BATCH * sink.width {
            sink.send()?;
        }
        Ok(())
    }

    /// Keeps the current row if it falls on the stride, halving the retained copy when full.
    fn retain_row(&mut self, t: f64) {
        let keep = self.taken.is_multiple_of(self.stride);
        self.taken += 1;
        if !keep {
            return;
        }
        self.time.push(t);
        let row = self.row.iter().zip(&mut self.row_text);
        for (c, (&x, text)) in self.columns.iter_mut().zip(row) {
            match &mut c.data {
                ColumnData::Numeric(v) => v.push(x),
                ColumnData::Text(v) => v.push(std::mem::take(text)),
            }
        }
        if self.time.len() >= Self::RETAINED {
            fn every_other<T: Clone>(v: &mut Vec<T>) {
                let kept: Vec<T> = v.iter().step_by(2).cloned().collect();
                *v = kept;
            }
            every_other(&mut self.time);
            for c in &mut self.columns {
                match &mut c.data {
                    ColumnData::Numeric(v) => every_other(v),
                    ColumnData::Text(v) => every_other(v),
                }
            }
            self.stride *= 2;
        }
    }
}

fn csv_field(s: &str) -> String {
    let mut field = Vec::new();
    push_csv_field(&mut field, s);
    String::from_utf8(field).unwrap_or_default()
}

/// Appends `s` to `line` as one CSV field: quoted (with doubled quotes) when it holds a comma, a
/// quote or a newline.
fn push_csv_field(line: &mut Vec<u8>, s: &str) {
    if s.contains([',', '"', '\n']) {
        line.push(b'"');
        for (i, part) in s.split('"').enumerate() {
            if i > 0 {
                line.extend_from_slice(b"\"\"");
            }
            line.extend_from_slice(part.as_bytes());
        }
        line.push(b'"');
    } else {
        line.extend_from_slice(s.as_bytes());
    }
}

impl Observer for TimeSeriesRecorder {
    fn observe(&mut self, t: f64, units: &mut [Box<dyn SimulationUnit>]) -> Result<()> {
        for (u, vrs, cols, buf) in &mut self.real_groups {
            let unit = &mut units[*u];
            unit.get_real(vrs, buf)?;
            for (&x, &ci) in buf.iter().zip(cols.iter()) {
                if !x.is_finite() {
                    // The rows before are written; the run ends with this error.
                    return Err(Error::NonFinite {
                        unit: unit.name().into(),
                        variable: self.columns[ci].variable.clone(),
                        value: x,
                        time: t,
                    });
                }
                self.row[ci] = x;
            }
        }
        for (u, vrs, cols, buf) in &mut self.integer_groups {
            units[*u].get_integer(vrs, buf)?;
            for (&x, &ci) in buf.iter().zip(cols.iter()) {
                self.row[ci] = x as f64;
            }
        }
        for (u, vrs, cols, buf) in &mut self.boolean_groups {
            units[*u].get_boolean(vrs, buf)?;
            for (&x, &ci) in buf.iter().zip(cols.iter()) {
                self.row[ci] = x as i32 as f64;
            }
        }
        for &k in &self.text_columns {
            let c = &self.columns[k];
            self.row_text[k] = units[c.unit].get_string(&[c.vr])?.pop().unwrap_or_default();
        }
        self.write_row(t)?;
        self.retain_row(t);
        Ok(())
    }
}

/// The perching-flip summary: fire time and error, gear hit, command peak, momentum drift.
/// What the plant cannot measure (a HIL unit against a real robot: the gear's ceiling contact,
/// the momentum) is `None`, null in `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FlipSummary {
    /// Whether the controller fired the gear.
    pub fired: bool,
    /// When the gear left: `plant.t_fired` (the start of the step whose `fire` input was true,
    /// whatever the master's call order), else the first communication point with
    /// `controller.fire` true (s).
    pub t_fire: Option<f64>,
    /// Attitude error then (rad): of the plant's attitude against the controller's target
    /// (`roll_d`, `pitch_d`, `yaw_d`) where both are there, else `controller.theta_err`.
    pub theta_err_at_fire: Option<f64>,
    /// `plant.gear_hit` at the end; `None` if not measured.
    pub gear_hit: Option<bool>,
    /// `plant.gear_hit_angle` at the end (rad), if hit.
    pub gear_hit_angle: Option<f64>,
    /// `plant.t_hit` at the end (s), if hit.
    pub t_hit: Option<f64>,
    /// Max over the run of the commands' components (rad/s): `plant.cmd_applied_{x,y,z}` (what
    /// the plant applied) where the plant reports them, else `controller.omega_cmd_{x,y,z}`.
    pub max_abs_omega_cmd: f64,
    /// Max over the run of |L(t) - L(0)| of plant.L_{x,y,z} (kg m^2/s); `None` if not
    /// measured.
    pub momentum_drift: Option<f64>,
    /// Macro steps.
    pub steps: u64,
    /// Wall-clock time of the stepping loop (s).
    pub wall_s: f64,
    /// Macro steps per wall-clock second.
    pub steps_per_s: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// End time reached (s).
    pub end_time: f64,
    /// Why the run ended early, if it did.
    pub ended_early: Option<String>,
}

/// Samples the flip's variables (units `plant` and `controller` by default).
#[derive(Debug, Clone)]
pub struct FlipSummaryObserver {
    plant: usize,
    controller: usize,
    fire: u32,
    theta_err: u32,
    cmd: [u32; 3],
    /// The plant's reals read at each point, in one call: the momentum, then (with a
    /// [`PlantRecord`]) the attitude and the applied commands.
    plant_reals: Vec<u32>,
    gear: (u32, u32, u32),
    l0: Option<[f64; 3]>,
    /// The plant's own record of the flip, when it has one (the Harpoon plant FMU does).
    record: Option<PlantRecord>,
    /// The summary so far.
    pub summary: FlipSummary,
}

/// What the plant reports of what it applied, and the controller's target.
#[derive(Debug, Clone)]
struct PlantRecord {
    t_fired: u32,
    gear_fired: u32,
    attitude: [u32; 9],
    applied: [u32; 3],
    /// `roll_d`, `pitch_d`, `yaw_d` of the controller.
    target: [u32; 3],
    /// The attitudes of the last two communication points.
    last: [Option<(f64, [f64; 9])>; 2],
}

/// `Rz(yaw) Ry(pitch) Rx(roll)`, row-major.
fn rotation_zyx(roll: f64, pitch: f64, yaw: f64) -> [f64; 9] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    [
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ]
}

/// The angle of `a^T b` for row-major rotation matrices.
fn rotation_angle_between(a: &[f64; 9], b: &[f64; 9]) -> f64 {
    let trace: f64 = (0..9).map(|k| a[k] * b[k]).sum();
    (0.5 * (trace - 1.0)).clamp(-1.0, 1.0).acos()
}

impl FlipSummaryObserver {
    /// Resolves the variables on the units named `plant` and `controller`.
    pub fn new(
        units: &[Box<dyn SimulationUnit>],
        plant: &str,
        controller: &str,
    ) -> Result<FlipSummaryObserver> {
        let vr = |u: &str, v: &str| -> Result<(usize, u32)> {
            let (ui, vi) = resolve_variable(units, u, v)?;
            Ok((ui, units[ui].variables()[vi].vr))
        };
        let (p, _) = vr(plant, plant::GEAR_HIT)?;
        let (c, fire) = vr(controller, controller::FIRE)?;
        let momentum = [
            vr(plant, plant::L[0])?.1,
            vr(plant, plant::L[1])?.1,
            vr(plant, plant::L[2])?.1,
        ];
        let record = PlantRecord::resolve(units, plant, controller);
        let mut plant_reals = momentum.to_vec();
        if let Some(rec) = &record {
            plant_reals.extend(rec.attitude.iter().chain(&rec.applied));
        }
        Ok(FlipSummaryObserver {
            plant: p,
            controller: c,
            fire,
            theta_err: vr(controller, controller::THETA_ERR)?.1,
            cmd: [
                vr(controller, controller::OMEGA_CMD[0])?.1,
                vr(controller, controller::OMEGA_CMD[1])?.1,
                vr(controller, controller::OMEGA_CMD[2])?.1,
            ],
            plant_reals,
            gear: (
                vr(plant, plant::GEAR_HIT)?.1,
                vr(plant, plant::GEAR_HIT_ANGLE)?.1,
                vr(plant, plant::T_HIT)?.1,
            ),
            l0: None,
            record,
            summary: FlipSummary::default(),
        })
    }

    /// Reads the end-of-run values (gear) and fills in run statistics.
    pub fn finish(
        &mut self,
        units: &mut [Box<dyn SimulationUnit>],
        report: &crate::master::RunReport,
        wall_s: f64,
        simulated_s: f64,
    ) -> Result<()> {
        let p = &mut units[self.plant];
        let mut hit = [false];
        p.get_boolean(&[self.gear.0], &mut hit)?;
        let mut x = [0.0; 2];
        p.get_real(&[self.gear.1, self.gear.2], &mut x)?;
        let s = &mut self.summary;
        s.gear_hit = Some(hit[0]);
        if hit[0] {
            s.gear_hit_angle = Some(x[0]);
            s.t_hit = Some(x[1]);
        }
        s.steps = report.steps;
        s.wall_s = wall_s;
        s.steps_per_s = if wall_s > 0.0 {
            report.steps as f64 / wall_s
        } else {
            0.0
        };
        s.real_time_factor = if wall_s > 0.0 {
            simulated_s / wall_s
        } else {
            0.0
        };
        s.end_time = report.end_time;
        s.ended_early = report.ended_early.clone();
        let p = &units[self.plant];
        s.gear_hit = s.gear_hit.filter(|_| p.measures(plant::GEAR_HIT));
        s.gear_hit_angle = s
            .gear_hit_angle
            .filter(|_| p.measures(plant::GEAR_HIT_ANGLE));
        s.t_hit = s.t_hit.filter(|_| p.measures(plant::T_HIT));
        if !plant::L.iter().all(|n| p.measures(n)) {
            s.momentum_drift = None;
        }
        Ok(())
    }
}

impl PlantRecord {
    /// The record's variables, if the plant and the controller have them all.
    fn resolve(
        units: &[Box<dyn SimulationUnit>],
        plant: &str,
        controller: &str,
    ) -> Option<PlantRecord> {
        let vr = |u: &str, v: &str| {
            let (ui, vi) = resolve_variable(units, u, v).ok()?;
            Some(units[ui].variables()[vi].vr)
        };
        let mut attitude = [0; 9];
        for (slot, n) in attitude.iter_mut().zip(plant::R) {
            *slot = vr(plant, n)?;
        }
        Some(PlantRecord {
            t_fired: vr(plant, plant::T_FIRED)?,
            gear_fired: vr(plant, plant::GEAR_FIRED)?,
            attitude,
            applied: [
                vr(plant, plant::CMD_APPLIED[0])?,
                vr(plant, plant::CMD_APPLIED[1])?,
                vr(plant, plant::CMD_APPLIED[2])?,
            ],
            target: [
                vr(controller, controller::ROLL_D)?,
                vr(controller, controller::PITCH_D)?,
                vr(controller, controller::YAW_D)?,
            ],
            last: [None, None],
        })
    }
}

impl FlipSummaryObserver {
    /// The plant-side observation: attitudes, applied commands (`reals`: the 9 `R_ij` and
    /// the 3 applied commands, read with the momentum), the gear leaving.
    fn observe_plant_record(
        &mut self,
        t: f64,
        reals: &[f64],
        units: &mut [Box<dyn SimulationUnit>],
    ) -> Result<()> {
        let Some(rec) = self.record.as_mut() else {
            return Ok(());
        };
        let p = &mut units[self.plant];
        let mut r = [0.0; 9];
        r.copy_from_slice(&reals[..9]);
        for &x in &reals[9..12] {
            self.summary.max_abs_omega_cmd = self.summary.max_abs_omega_cmd.max(x.abs());
        }
        rec.last = [rec.last[1], Some((t, r))];
        if self.summary.fired {
            return Ok(());
        }
        let mut fired = [false];
        p.get_boolean(&[rec.gear_fired], &mut fired)?;
        if !fired[0] {
            return Ok(());
        }
        let mut t_fired = [0.0];
        p.get_real(&[rec.t_fired], &mut t_fired)?;
        let mut target = [0.0; 3];
        units[self.controller].get_real(&rec.target, &mut target)?;
        let r_d = rotation_zyx(target[0], target[1], target[2]);
        // The gear left at the start of the last step: the attitude of that point.
        let at_fire = rec.last.iter().flatten().min_by(|a, b| {
            (a.0 - t_fired[0])
                .abs()
                .total_cmp(&(b.0 - t_fired[0]).abs())
        });
        self.summary.fired = true;
        self.summary.t_fire = Some(t_fired[0]);
        self.summary.theta_err_at_fire = at_fire.map(|(_, r)| rotation_angle_between(&r_d, r));
        Ok(())
    }
}

impl Observer for FlipSummaryObserver {
    fn observe(&mut self, t: f64, units: &mut [Box<dyn SimulationUnit>]) -> Result<()> {
        let mut reals = [0.0; 15];
        let reals = &mut reals[..self.plant_reals.len()];
        units[self.plant].get_real(&self.plant_reals, reals)?;
        let (l, record_reals) = reals.split_at(3);
        if self.record.is_some() {
            self.observe_plant_record(t, record_reals, units)?;
        } else {
            let c = &mut units[self.controller];
            let mut cmd = [0.0; 3];
            c.get_real(&self.cmd, &mut cmd)?;
            for x in cmd {
                self.summary.max_abs_omega_cmd = self.summary.max_abs_omega_cmd.max(x.abs());
            }
        }
        let c = &mut units[self.controller];
        if !self.summary.fired && self.record.is_none() {
            let mut fire = [false];
            c.get_boolean(&[self.fire], &mut fire)?;
            if fire[0] {
                let mut e = [0.0];
                c.get_real(&[self.theta_err], &mut e)?;
                self.summary.fired = true;
                self.summary.t_fire = Some(t);
                self.summary.theta_err_at_fire = Some(e[0]);
            }
        }
        let l = [l[0], l[1], l[2]];
        let l0 = *self.l0.get_or_insert(l);
        let d = ((l[0] - l0[0]).powi(2) + (l[1] - l0[1]).powi(2) + (l[2] - l0[2]).powi(2)).sqrt();
        self.summary.momentum_drift = Some(self.summary.momentum_drift.map_or(d, |m| m.max(d)));
        Ok(())
    }
}

/// Formats a real for CSV: shortest round-trip text, in scientific notation for very small or
/// very large magnitudes (so `1e-20` is not written as 22 zeros).
pub fn format_real(x: f64) -> String {
    let mut s = Vec::new();
    write_real(&mut s, x);
    // ASCII digits, signs, '.', 'e', "NaN", "inf".
    String::from_utf8(s).unwrap_or_default()
}

/// Appends [`format_real`]'s text of `x` to `line`, without allocating: the shortest
/// round-trip digits from `serde_json`'s formatter (zmij, about a quarter of the cost of
/// `core::fmt`'s), laid out as `core::fmt` lays them out (`1` not `1.0`, `1e16` not `1e+16`;
/// zmij switches to the exponent form at the same magnitudes), except where the two may choose
/// different digits (a value exactly halfway between two shortest candidates: see
/// `tie_free`), which go through `core::fmt` itself. The unit test
/// `write_real_is_format_real` compares the two on a million values.
pub fn write_real(line: &mut Vec<u8>, x: f64) {
    if x.is_finite() && tie_free(x) {
        let start = line.len();
        // Writing to a Vec cannot fail; zmij writes ASCII straight into the row.
        if serde_json::to_writer(&mut *line, &x).is_ok() {
            if !scientific(x) {
                // `100.0`, `0.0`: core::fmt writes `100`, `0`.
                if line.ends_with(b".0") {
                    line.truncate(line.len() - 2);
                }
            } else if let Some(plus) = line[start..].iter().position(|&b| b == b'+') {
                // `1e+16`: core::fmt writes `1e16` (and `1e-7` as zmij does).
                line.remove(start + plus);
            }
            return;
        }
        line.truncate(start);
    }
    write_real_fmt(line, x);
}

/// Whether [`format_real`] writes `x` with an exponent (very small or very large magnitudes).
fn scientific(x: f64) -> bool {
    let a = x.abs();
    a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a)
}

/// [`write_real`] through `core::fmt` (the definition of the text).
fn write_real_fmt(line: &mut Vec<u8>, x: f64) {
    // Writing to a Vec cannot fail.
    let _ = if scientific(x) {
        write!(line, "{x:e}")
    } else {
        write!(line, "{x}")
    };
}

/// Whether no two shortest round-trip digit strings of `x` can be equally close to it, so that
/// every correct shortest formatter prints the same digits (`core::fmt` breaks such ties
/// upwards, zmij to even). A tie needs the exact decimal value of `x` to have at most 18
/// significant digits: `x = m 2^e` (m odd) has `log10(m 5^-e)` of them for `e < 0`, and an
/// integer below 2^53 is its own unique shortest form. Physical values (long binary fractions)
/// are all tie-free; short ones like 0.5 or 1e13 + 0.25 are not, and are formatted by
/// `core::fmt`.
fn tie_free(x: f64) -> bool {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    let fraction = bits & ((1u64 << 52) - 1);
    let (mut m, mut e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), biased - 1075)
    };
    if m == 0 {
        return true;
    }
    let zeros = m.trailing_zeros();
    m >>= zeros;
    e += i64::from(zeros);
    if e >= 0 {
        return e < 53 && m < (1u64 << (53 - e));
    }
    // A lower bound of log10(m 5^-e); above 18 the value has at least 19 significant digits.
    let digits =
        f64::from(63 - m.leading_zeros()) * std::f64::consts::LOG10_2 + (-e) as f64 * LOG10_5;
    digits > 18.01
}

/// log10(5).
const LOG10_5: f64 = 0.698_970_004_336_018_8;

/// Appends an integer column's value (an `i64` as `core::fmt` writes it) without allocating.
fn write_integer(line: &mut Vec<u8>, x: i64) {
    match x {
        0 => line.push(b'0'),
        1 => line.push(b'1'),
        _ => {
            let _ = write!(line, "{x}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{poll, receive, tie_free, write_real, write_real_fmt};
    use super::{write_integer, Cell, Column, ColumnData, CsvSink, TimeSeriesRecorder};

    /// Rows of (time, real, integer, text) through the writer thread: the file is the rows
    /// formatted in order, across batch boundaries and the last partial batch, whether the
    /// run's length is unknown, as expected, or ends before or after the rows expected (the
    /// writer's spinning waits change nothing written).
    #[test]
    fn the_writer_thread_writes_every_row_in_order() {
        let rows = 3 * CsvSink::ROWS_PER_BATCH + 5;
        for expected in [
            None,
            Some(rows),
            Some(rows - 20),
            Some(rows + 40),
            Some(rows - 5),
        ] {
            write_rows(rows, expected.map(|n| n as u64));
        }
    }

    fn write_rows(rows: usize, expected: Option<u64>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        let out = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut sink =
            CsvSink::start(&path, out, vec![Cell::Real, Cell::Integer, Cell::Text]).unwrap();
        sink.rows_expected = expected;
        // Spinning waits whatever the machine's processors.
        sink.spin = true;
        let mut want = Vec::new();
        for k in 0..rows {
            let (t, x, n) = (k as f64 * 0.005, (k as f64).sin() * 1e-7, k as i64 - 7);
            let text = format!("s,{k}");
            sink.batch.values.extend_from_slice(&[t, x, n as f64, 0.0]);
            sink.batch.texts.push(text.clone());
            if sink.batch.values.len() >= CsvSink::ROWS_PER_BATCH * sink.width {
                sink.send().unwrap();
            }
            write_real(&mut want, t);
            want.push(b',');
            write_real(&mut want, x);
            want.push(b',');
            write_integer(&mut want, n);
            want.extend_from_slice(format!(",\"{text}\"\n").as_bytes());
        }
        sink.close().unwrap();
        assert_eq!(
            String::from_utf8(std::fs::read(&path).unwrap()).unwrap(),
            String::from_utf8(want).unwrap(),
            "{expected:?} rows expected"
        );
    }

    /// A spinning wait that outlasts [`CsvSink::SPIN`] falls back to sleeping and still gets
    /// the message; a hang-up ends either wait.
    #[test]
    fn a_spinning_wait_that_times_out_still_receives() {
        for spin in [true, false] {
            let (tx, rx) = std::sync::mpsc::sync_channel::<u32>(1);
            let late = std::thread::spawn(move || {
                std::thread::sleep(5 * CsvSink::SPIN);
                tx.send(7).unwrap();
            });
            assert_eq!(receive(&rx, spin), Ok(7));
            late.join().unwrap();
            assert!(receive(&rx, spin).is_err(), "hung up");
        }
    }

    /// The polling wait finds a message sent while it waits (nobody wakes it), returns early
    /// when unparked, and ends on a hang-up.
    #[test]
    fn a_polling_wait_finds_messages_without_being_woken() {
        use std::time::{Duration, Instant};
        let (tx, rx) = std::sync::mpsc::sync_channel::<u32>(4);
        let late = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(3));
            tx.send(7).unwrap();
            tx
        });
        let short = Duration::from_micros(100);
        assert_eq!(poll(&rx, short, Duration::from_millis(1)), Ok(7));
        let tx = late.join().unwrap();
        // Waits of a minute, cut short by an unpark once a message is there.
        let me = std::thread::current();
        let waker = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(3));
            tx.send(8).unwrap();
            me.unpark();
            tx
        });
        let t0 = Instant::now();
        let minute = Duration::from_secs(60);
        assert_eq!(poll(&rx, minute, minute), Ok(8));
        assert!(t0.elapsed() < Duration::from_secs(30), "{:?}", t0.elapsed());
        drop(waker.join().unwrap());
        assert!(poll(&rx, short, short).is_err(), "hung up");
    }

    /// The rows expected count what was handed over and batched before the length was known,
    /// whichever of `reserve` and `stream_to` comes first.
    #[test]
    fn the_rows_expected_count_every_row_of_the_run() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        for reserve_first in [true, false] {
            let mut rec = TimeSeriesRecorder {
                row: vec![0.0],
                row_text: vec![String::new()],
                stride: 1,
                ..TimeSeriesRecorder::default()
            };
            rec.columns.push(Column {
                name: "x".into(),
                unit: 0,
                vr: 0,
                variable: "x".into(),
                kind: crate::fmi2::model_description::VariableType::Real,
                data: ColumnData::Numeric(Vec::new()),
            });
            if reserve_first {
                rec.reserve(201);
            }
            rec.stream_to(&path).unwrap();
            // Rows taken before the length is known: 20 handed over or batched.
            for k in 0..20 {
                rec.write_row(k as f64).unwrap();
                rec.retain_row(k as f64);
            }
            if !reserve_first {
                rec.reserve(201);
            }
            // 201 samples in all, 20 of them taken already.
            let sink = rec.sink.as_ref().unwrap();
            assert_eq!(
                sink.rows_expected,
                Some(201),
                "reserve first: {reserve_first}"
            );
            rec.finish().unwrap();
        }
    }

    /// Waits spin only for the rows after the last full batch of a run of known length: for
    /// the flip's 201 rows in batches of 16, after the batch that ends at row 192. Never for an
    /// unknown length, past the end expected, or on one processor.
    #[test]
    fn waits_spin_only_before_the_last_rows_expected() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        let out = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut sink = CsvSink::start(&path, out, vec![Cell::Real]).unwrap();
        let batch = CsvSink::ROWS_PER_BATCH as u64;
        let spinning = |sink: &mut CsvSink, expected: Option<u64>| -> Vec<u64> {
            sink.rows_expected = expected;
            (0..30)
                .map(|k| k * batch)
                .filter(|&sent| {
                    sink.rows_sent = sent;
                    sink.ends_soon()
                })
                .collect()
        };
        sink.spin = true;
        assert_eq!(spinning(&mut sink, Some(201)), [12 * batch]);
        assert_eq!(spinning(&mut sink, Some(12 * batch)), [12 * batch]);
        assert_eq!(spinning(&mut sink, None), Vec::<u64>::new());
        sink.spin = false;
        assert_eq!(spinning(&mut sink, Some(201)), Vec::<u64>::new());
        sink.rows_sent = 0;
        sink.close().unwrap();
    }

    /// A disk that fails (Linux's /dev/full: every write is ENOSPC) is reported, with the
    /// path, by a later row or by the close; nothing panics or hangs.
    #[test]
    fn a_write_error_of_the_writer_thread_is_reported_with_the_path() {
        let path = std::path::Path::new("/dev/full");
        let Ok(file) = std::fs::OpenOptions::new().write(true).open(path) else {
            return; // not Linux
        };
        let mut sink =
            CsvSink::start(path, std::io::BufWriter::new(file), vec![Cell::Real]).unwrap();
        let mut error = None;
        for k in 0..100_000 {
            sink.batch.values.extend_from_slice(&[k as f64, 0.1]);
            if sink.batch.values.len() >= CsvSink::ROWS_PER_BATCH * sink.width {
                if let Err(e) = sink.send() {
                    error = Some(e);
                    break;
                }
            }
        }
        let e = error
            .or_else(|| sink.close().err())
            .expect("the write error is reported");
        assert!(e.to_string().contains("/dev/full"), "{e}");
        // Closing again reports nothing new and does not hang.
        assert!(sink.close().is_ok());
    }

    fn both(x: f64) -> (String, String) {
        let (mut fast, mut reference) = (Vec::new(), Vec::new());
        write_real(&mut fast, x);
        write_real_fmt(&mut reference, x);
        (
            String::from_utf8(fast).unwrap(),
            String::from_utf8(reference).unwrap(),
        )
    }

    /// `write_real` writes exactly what `core::fmt` writes: random bit patterns, random
    /// mantissas over 60 decades, integers, communication times, the neighbours of every power
    /// of ten (the layout switches at 1e-5 and 1e16), ties (which must take `core::fmt`).
    #[test]
    fn write_real_is_format_real() {
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut values = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            1e16,
            1e-5,
            9.99e-6,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            5e-324,
            9_007_199_254_740_993.0,
            // Ties (exactly halfway between two 16-digit forms), written as exact sums.
            662_936_471_232_937.0 + 0.25,
            -76_279_143_351_208.0 - 0.125,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for _ in 0..200_000 {
            values.push(f64::from_bits(next()));
            let decade = (next() % 60) as i32 - 30;
            let mantissa = (next() >> 11) as f64 / (1u64 << 53) as f64;
            values.push(mantissa * 10f64.powi(decade));
        }
        for i in 0..50_000i64 {
            values.extend([
                i as f64,
                i as f64 * 0.005,
                -(i as f64) * 1e-3,
                (i as f64).sin(),
            ]);
        }
        for decade in -330..310 {
            let p = 10f64.powi(decade);
            for d in -20i64..=20 {
                values.push(f64::from_bits((p.to_bits() as i64 + d) as u64));
            }
        }
        for x in values {
            let (fast, reference) = both(x);
            assert_eq!(fast, reference, "{x:?} (bits {:#x})", x.to_bits());
        }
        assert!(!tie_free(662_936_471_232_937.0 + 0.25));
        assert!(tie_free(0.1) && tie_free(1.0) && tie_free(0.0));
    }
}
