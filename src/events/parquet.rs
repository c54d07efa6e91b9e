//! [`ParquetSink`]: streams collision events to a `collision_events` Parquet file. The DEM thread only buffers
//! rows; each full batch goes through a bounded channel to one writer thread that converts it to columns and
//! encodes it, so the encoding overlaps the simulation instead of stopping it. One consumer in FIFO order writes
//! the same rows in the same order as a serial writer, and batches of a multiple of 1024 rows keep the Parquet
//! writer's internal mini-batches (1024 rows) and hence its pages unchanged: the file is the same byte for byte.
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
        })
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
        self.tx = None;
        self.join().map(|_| ())
    }

    /// Closes the channel and waits for the writer thread.
    fn join(&mut self) -> Result<TableWriter, EventsError> {
        self.tx = None;
        let worker = self
            .worker
            .take()
            .ok_or_else(|| EventsError::Writer("the sink is already finished".into()))?;
        worker
            .join()
            .map_err(|_| EventsError::Writer("the writer thread panicked".into()))?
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
        self.buf.push(event.clone());
        self.count += 1;
        if self.buf.len() >= BATCH_ROWS {
            self.flush()?;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<u64, EventsError> {
        self.flush()?;
        if self.worker.is_some() {
            self.join()?.finish()?;
        }
        Ok(self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
