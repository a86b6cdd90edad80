//! An event log of its own (`--events-file`), written as the run goes:
//! CSV or NDJSON, by the file's extension.

use std::io::{self, BufWriter, Write};
use std::path::Path;

use super::json::kind_name;
use super::output::AtomicFile;
use crate::vocabulary::Event;

/// The format of an events file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventFormat {
    /// `t,cycle,t_cycle,kind,mode,x1,v1,x2,v2` with a header; numbers in Rust's shortest
    /// round-trip form, as the trajectory.
    Csv,
    /// One JSON object a line, with the fields of the report's events.
    Ndjson,
}

impl EventFormat {
    /// The format a path's extension names (`.csv`; `.ndjson` or `.jsonl`).
    pub fn of_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "csv" => Some(EventFormat::Csv),
            "ndjson" | "jsonl" => Some(EventFormat::Ndjson),
            _ => None,
        }
    }
}

/// An events file being written; [`EventFile::commit`] puts it in place.
pub struct EventFile {
    out: BufWriter<AtomicFile>,
    format: EventFormat,
    name: String,
}

impl EventFile {
    /// Starts the file at `path` (a CSV file gets its header at once).
    pub fn create(path: &Path, format: EventFormat) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, AtomicFile::create(path)?);
        if format == EventFormat::Csv {
            out.write_all(b"t,cycle,t_cycle,kind,mode,x1,v1,x2,v2\n")?;
        }
        Ok(Self {
            out,
            format,
            name: path.display().to_string(),
        })
    }

    /// The path as given.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Appends an event.
    pub fn write(&mut self, e: &Event) -> io::Result<()> {
        match self.format {
            EventFormat::Csv => writeln!(
                self.out,
                "{:e},{},{:e},{},{},{:e},{:e},{:e},{:e}",
                e.t,
                e.cycle,
                e.t_cycle,
                kind_name(e.kind),
                e.mode,
                e.x1,
                e.v1,
                e.x2,
                e.v2
            ),
            EventFormat::Ndjson => {
                serde_json::to_writer(&mut self.out, e).map_err(io::Error::other)?;
                self.out.write_all(b"\n")
            }
        }
    }

    /// Flushes the file to disk and puts it in place.
    pub fn commit(self) -> io::Result<()> {
        self.out.into_inner().map_err(|e| e.into_error())?.commit()
    }
}
