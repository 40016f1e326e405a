//! The recorder's `trace.mcap` sink, written on a thread of its own.
//!
//! The recording thread is the one that drains the ECUs' buffers; in lockstep the whole chain
//! waits on it once a buffer is full. JSON formatting and LZ4 for five messages a row cost
//! several microseconds, so the sink only copies each row (a `Sample` is plain data) into a
//! batch and hands full batches over a bounded channel to the writer thread, which does the
//! rest at a lower scheduling priority (nice 10) and, in a run that pins its chain, off the
//! chain's CPUs: it takes CPU the ECUs leave, and when it falls behind the channel's bound
//! holds memory flat by making the recorder wait.

use super::{LogTime, McapWriter, TraceRow, MCAP_FILE};
use crate::report::sink::RecordSink;
use crate::report::Event;
use crate::sample::Sample;
use crate::scenario::{Scenario, TimeMode};
use std::path::Path;
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Rows per batch handed to the writer (one channel operation per batch, not per row).
const BATCH: usize = 256;
/// Batches in flight at most: BATCH x QUEUE rows (about 6 MB of samples) before the recorder
/// waits for the writer.
const QUEUE: usize = 64;
/// The writer thread's nice value: below the ECUs and the recording thread.
const WRITER_NICE: i32 = 10;

// Rows are nearly every record: boxing them to shrink the rare events' slots would cost an
// allocation per row.
#[allow(clippy::large_enum_variant)]
enum Record {
    Row(Sample, Arc<str>),
    Event(Event),
}

/// The recorder's sink that writes `trace.mcap` as rows arrive, on its own thread.
pub struct McapTrace {
    batch: Vec<Record>,
    tx: Option<SyncSender<Vec<Record>>>,
    worker: Option<JoinHandle<std::io::Result<()>>>,
    /// The last row's controller name, shared by the rows after it.
    name: Option<Arc<str>>,
}

impl McapTrace {
    /// `trace.mcap` in `dir` for a run of `sc` (the file is created here, so a bad path fails
    /// at once). `off_cpus`: the CPUs the writer keeps off (those the run pins its chain to),
    /// when the process may use another.
    pub fn create(dir: &Path, sc: &Scenario, off_cpus: &[usize]) -> std::io::Result<Self> {
        let log_time = match sc.timing.mode {
            TimeMode::Lockstep => LogTime::Simulated,
            TimeMode::Realtime => LogTime::Wall,
        };
        let meta = super::run_metadata(sc, log_time, "recorded live");
        let ts_ns = (sc.ts_s * 1e9).round() as u64;
        let w = McapWriter::create(&dir.join(MCAP_FILE), log_time, ts_ns, meta)?;
        let (tx, rx) = sync_channel::<Vec<Record>>(QUEUE);
        let off_cpus = off_cpus.to_vec();
        let worker = std::thread::Builder::new()
            .name("mcap".into())
            .spawn(move || {
                bus::rt_sched::lower_this_thread(WRITER_NICE, &off_cpus);
                let path = w.path().to_path_buf();
                write_batches(w, rx.iter())
                    .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))
            })?;
        Ok(Self {
            batch: Vec::with_capacity(BATCH),
            tx: Some(tx),
            worker: Some(worker),
            name: None,
        })
    }

    fn push(&mut self, r: Record) -> std::io::Result<()> {
        self.batch.push(r);
        if self.batch.len() >= BATCH {
            self.send()?;
        }
        Ok(())
    }

    fn send(&mut self) -> std::io::Result<()> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(batch).is_ok());
        if sent {
            return Ok(());
        }
        // The writer stopped early: report why.
        Err(self.join().err().unwrap_or_else(|| {
            std::io::Error::other(format!("{MCAP_FILE}: the writer thread stopped"))
        }))
    }

    /// Ends the channel and waits for the writer to finish the file.
    fn join(&mut self) -> std::io::Result<()> {
        self.tx = None;
        match self.worker.take().map(JoinHandle::join) {
            None => Ok(()),
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(std::io::Error::other(format!(
                "{MCAP_FILE}: the writer thread panicked"
            ))),
        }
    }
}

fn write_batches(
    mut w: McapWriter,
    batches: impl Iterator<Item = Vec<Record>>,
) -> std::io::Result<()> {
    for batch in batches {
        for r in batch {
            match r {
                Record::Row(s, name) => w.row(&TraceRow::of(&s, &name))?,
                Record::Event(e) => w.event(&e)?,
            }
        }
    }
    w.finish()
}

impl RecordSink for McapTrace {
    fn row(&mut self, s: &Sample, controller: &str) -> std::io::Result<()> {
        let name = match &self.name {
            Some(n) if **n == *controller => n.clone(),
            _ => self.name.insert(Arc::from(controller)).clone(),
        };
        self.push(Record::Row(*s, name))
    }

    fn event(&mut self, e: &Event) -> std::io::Result<()> {
        self.push(Record::Event(e.clone()))
    }

    fn close(&mut self, _complete: bool) -> std::io::Result<()> {
        let sent = self.send();
        let joined = self.join();
        sent.and(joined)
    }
}

impl Drop for McapTrace {
    /// A sink dropped without `close` (a panic unwinding) still leaves an indexed file.
    fn drop(&mut self) {
        let _ = self.send();
        let _ = self.join();
    }
}
