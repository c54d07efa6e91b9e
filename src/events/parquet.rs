//! [`ParquetSink`]: streams collision events to a `collision_events` Parquet file, buffering at most one row
//! group in memory.
use super::schema::COLLISION_EVENTS;
use super::{CollisionEvent, EventSink, EventsError, Flow};
use crate::io::{Column, TableWriter};
use std::path::Path;

/// Rows buffered before a batch is handed to the Parquet writer.
const BATCH_ROWS: usize = 65_536;

pub struct ParquetSink {
    writer: Option<TableWriter>,
    buf: Vec<CollisionEvent>,
    count: u64,
}

impl ParquetSink {
    pub fn create(path: &Path, metadata: &[(String, String)]) -> Result<Self, EventsError> {
        Ok(Self {
            writer: Some(TableWriter::create(path, &COLLISION_EVENTS, metadata)?),
            buf: Vec::with_capacity(BATCH_ROWS),
            count: 0,
        })
    }

    fn flush(&mut self) -> Result<(), EventsError> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let cols = events_to_columns(&self.buf);
        self.buf.clear();
        self.writer.as_mut().expect("open").write(cols)?;
        Ok(())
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
        if let Some(w) = self.writer.take() {
            w.finish()?;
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
}
