//! [`ParquetSink`]: streams collision events to a `collision_events` Parquet file. The DEM thread only buffers
//! rows; each full batch goes through a bounded channel to one writer thread that converts it to columns and
//! encodes it, so the encoding overlaps the simulation instead of stopping it. One consumer in FIFO order writes
//! the same rows in the same order as a serial writer, and batches of a multiple of 1024 rows keep the Parquet
//! writer's internal mini-batches (1024 rows) and hence its pages unchanged: the file is the same byte for byte.
//! (That holds for non-nullable columns, as every schema column is; nullable ones would be cut at 20 000 rows, which
//! 8 192 does not divide. Test `the_threaded_sink_writes_the_serial_writers_bytes`.)
//! At most `QUEUE + 2` batches are in memory.
use super::schema::COLLISION_EVENTS;
use super::{CollisionEvent, EventSink, EventsError, Flow};
use crate::io::{Column, TableWriter};
use std::path::Path;
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Rows buffered before a batch is handed to the writer thread (a multiple of 1024, see the module doc).
const BATCH_ROWS: usize = 8_192;
/// Batches that may wait for the writer thread before `record` blocks.
const QUEUE: usize = 4;

pub struct ParquetSink {
    tx: Option<SyncSender<Vec<CollisionEvent>>>,
    /// Returns the open writer once the channel closes (the file is renamed into place only by `finish`).
    worker: Option<JoinHandle<Result<TableWriter, EventsError>>>,
    buf: Vec<CollisionEvent>,
    count: u64,
    /// Why the sink takes no more rows (an earlier error, or `finish`); later calls return it as an error.
    closed: Option<String>,
}

impl ParquetSink {
    pub fn create(path: &Path, metadata: &[(String, String)]) -> Result<Self, EventsError> {
        let mut writer = TableWriter::create(path, &COLLISION_EVENTS, metadata)?;
        let (tx, rx) = sync_channel::<Vec<CollisionEvent>>(QUEUE);
        let worker = std::thread::Builder::new()
            .name("granflow-events".into())
            .spawn(move || {
                for batch in rx {
                    writer.write(events_to_columns(&batch))?;
                }
                Ok(writer)
            })
            .map_err(|e| EventsError::Writer(e.to_string()))?;
        Ok(Self {
            tx: Some(tx),
            worker: Some(worker),
            buf: Vec::with_capacity(BATCH_ROWS),
            count: 0,
            closed: None,
        })
    }

    fn check_open(&self) -> Result<(), EventsError> {
        match &self.closed {
            Some(why) => Err(EventsError::Writer(format!("the events sink is closed: {why}"))),
            None => Ok(()),
        }
    }

    /// Marks the sink closed by `e` and returns `e`.
    fn fail(&mut self, e: EventsError) -> EventsError {
        self.closed = Some(format!("an earlier write failed: {e}"));
        e
    }

    /// Sends the buffered rows to the writer thread; a failed send means the thread stopped on an error, which
    /// is returned.
    fn flush(&mut self) -> Result<(), EventsError> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.buf, Vec::with_capacity(BATCH_ROWS));
        let sent = self.tx.as_ref().map(|tx| tx.send(batch).is_ok());
        if sent == Some(true) {
            return Ok(());
        }
        // The thread stopped: its error, or (should it have returned without one) that the rows were lost.
        let e = match self.join() {
            Err(e) => e,
            Ok(_) => EventsError::Writer("the writer thread stopped before the end of the rows".into()),
        };
        Err(self.fail(e))
    }

    /// Closes the channel and waits for the writer thread.
    fn join(&mut self) -> Result<TableWriter, EventsError> {
        self.tx = None;
        let worker = self
            .worker
            .take()
            .ok_or_else(|| EventsError::Writer("the sink is already finished".into()))?;
        worker.join().map_err(|payload| {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            EventsError::Writer(format!("the writer thread panicked: {what}"))
        })?
    }
}

impl Drop for ParquetSink {
    /// An unfinished sink (a failed or stopped run) waits for its writer thread, whose writer then removes its
    /// temp file: no partial file is left behind.
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// Converts events to columns in `collision_events` schema order.
pub fn events_to_columns(ev: &[CollisionEvent]) -> Vec<Column> {
    macro_rules! f64s {
        ($f:ident) => {
            Column::F64(ev.iter().map(|e| e.$f).collect())
        };
    }
    macro_rules! u32s {
        ($f:ident) => {
            Column::U32(ev.iter().map(|e| e.$f).collect())
        };
    }
    macro_rules! bools {
        ($f:ident) => {
            Column::Bool(ev.iter().map(|e| e.$f).collect())
        };
    }
    vec![
        Column::U64(ev.iter().map(|e| e.i).collect()),
        Column::U64(ev.iter().map(|e| e.j).collect()),
        bools!(wall),
        f64s!(radius_i),
        f64s!(radius_j),
        u32s!(size_class_i),
        u32s!(size_class_j),
        u32s!(porosity_class_i),
        u32s!(porosity_class_j),
        f64s!(porosity_i),
        f64s!(porosity_j),
        f64s!(liquid_i),
        f64s!(liquid_j),
        f64s!(t_first),
        f64s!(duration),
        f64s!(v_n_first),
        f64s!(v_t_first),
        f64s!(v_n_sep),
        f64s!(max_overlap),
        f64s!(max_force_n),
        bools!(bridge_formed),
        bools!(bridge_ruptured),
        f64s!(bridge_volume),
        f64s!(axial_position),
        Column::Str(ev.iter().map(|e| e.element.as_str().to_string()).collect()),
        bools!(open_at_end),
    ]
}

impl EventSink for ParquetSink {
    fn record(&mut self, event: &CollisionEvent) -> Result<Flow, EventsError> {
        self.check_open()?;
        self.buf.push(event.clone());
        self.count += 1;
        if self.buf.len() >= BATCH_ROWS {
            self.flush()?;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<u64, EventsError> {
        self.check_open()?;
        self.flush()?;
        let done = self.join().and_then(|w| w.finish().map_err(EventsError::from));
        match done {
            Ok(_) => {
                self.closed = Some("finished".into());
                Ok(self.count)
            }
            Err(e) => Err(self.fail(e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::ElementKind;
    use crate::io::read_table;

    #[test]
    fn streams_events_to_parquet() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ev.parquet");
        let mut s = ParquetSink::create(&p, &[]).unwrap();
        for k in 0..1000u64 {
            let e = CollisionEvent {
                i: k,
                j: k + 1,
                v_n_first: k as f64,
                ..Default::default()
            };
            s.record(&e).unwrap();
        }
        assert_eq!(s.finish().unwrap(), 1000);
        let t = read_table(&p, &COLLISION_EVENTS).unwrap();
        assert_eq!(t.rows(), 1000);
        assert_eq!(t.col("v_n_first_m_s").unwrap().as_f64().unwrap()[999], 999.0);
    }

    /// The writer thread's 8 192-row batches give the same file, byte for byte, as the serial writer's one
    /// `TableWriter::write` per 65 536 rows (what the sink did before the thread), over three row groups.
    #[test]
    fn the_threaded_sink_writes_the_serial_writers_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let n = 2 * 65_536 + 1_234;
        let events: Vec<CollisionEvent> = (0..n as u64)
            .map(|k| CollisionEvent {
                i: k,
                j: k * 7 % 1000,
                wall: k % 11 == 0,
                t_first: 1e-6 * k as f64,
                v_n_first: (k % 97) as f64 * 0.01,
                element: if k % 3 == 0 {
                    ElementKind::Kneading
                } else {
                    ElementKind::None
                },
                ..Default::default()
            })
            .collect();
        let meta = [("key".to_string(), "value".to_string())];
        let threaded = dir.path().join("threaded.parquet");
        let mut s = ParquetSink::create(&threaded, &meta).unwrap();
        for e in &events {
            s.record(e).unwrap();
        }
        s.finish().unwrap();
        let serial = dir.path().join("serial.parquet");
        let mut w = TableWriter::create(&serial, &COLLISION_EVENTS, &meta).unwrap();
        for chunk in events.chunks(65_536) {
            w.write(events_to_columns(chunk)).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(std::fs::read(&threaded).unwrap(), std::fs::read(&serial).unwrap());
    }

    /// A sink whose file cannot be written reports the error, and stays closed: a later `finish` is an error
    /// too, not a success with rows that were never written.
    #[test]
    fn a_failed_sink_stays_failed() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ev.parquet");
        let mut s = ParquetSink::create(&p, &[]).unwrap();
        s.record(&CollisionEvent::default()).unwrap();
        // The rename into place fails: the target's parent directory is gone.
        std::fs::remove_dir_all(dir.path()).unwrap();
        assert!(s.finish().is_err());
        assert!(s.finish().is_err());
        assert!(s.record(&CollisionEvent::default()).is_err());
    }

    /// Several batches through the writer thread land in order, and a sink dropped without `finish` leaves no
    /// file behind (the writer's temp file is removed).
    #[test]
    fn batches_arrive_in_order_and_an_unfinished_sink_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ev.parquet");
        let n = 3 * BATCH_ROWS as u64 + 17;
        let mut s = ParquetSink::create(&p, &[]).unwrap();
        for k in 0..n {
            let e = CollisionEvent {
                i: k,
                t_first: k as f64,
                ..Default::default()
            };
            s.record(&e).unwrap();
        }
        assert_eq!(s.finish().unwrap(), n);
        let t = read_table(&p, &COLLISION_EVENTS).unwrap();
        let t_first = t.col("t_first_s").unwrap().as_f64().unwrap();
        assert_eq!(t_first.len() as u64, n);
        assert!(t_first.iter().enumerate().all(|(k, &v)| v == k as f64));

        let q = dir.path().join("dropped.parquet");
        let mut s = ParquetSink::create(&q, &[]).unwrap();
        for _ in 0..BATCH_ROWS + 5 {
            s.record(&CollisionEvent::default()).unwrap();
        }
        drop(s);
        assert!(!q.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "only the finished file remains"
        );
    }
}
