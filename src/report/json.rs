//! Pieces of a pretty-printed JSON document: values serialised by
//! serde_json itself at a given depth, so that a report written in pieces
//! is byte for byte `serde_json::to_string_pretty` of the whole.

use std::io::{self, Write};

use serde::Serialize;
use serde_json::ser::Formatter;

/// serde_json's `PrettyFormatter` (two spaces an indent), starting `depth`
/// levels deep.
struct Indented {
    depth: usize,
    has_value: bool,
}

fn indent<W: ?Sized + Write>(w: &mut W, depth: usize) -> io::Result<()> {
    for _ in 0..depth {
        w.write_all(b"  ")?;
    }
    Ok(())
}

impl Formatter for Indented {
    fn begin_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        w.write_all(b"[")
    }

    fn end_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.depth -= 1;
        if self.has_value {
            w.write_all(b"\n")?;
            indent(w, self.depth)?;
        }
        w.write_all(b"]")
    }

    fn begin_array_value<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        w.write_all(if first { b"\n" } else { b",\n" })?;
        indent(w, self.depth)
    }

    fn end_array_value<W: ?Sized + Write>(&mut self, _: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }

    fn begin_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        w.write_all(b"{")
    }

    fn end_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.depth -= 1;
        if self.has_value {
            w.write_all(b"\n")?;
            indent(w, self.depth)?;
        }
        w.write_all(b"}")
    }

    fn begin_object_key<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        w.write_all(if first { b"\n" } else { b",\n" })?;
        indent(w, self.depth)
    }

    fn begin_object_value<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        w.write_all(b": ")
    }

    fn end_object_value<W: ?Sized + Write>(&mut self, _: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

/// Writes `value` as it appears `depth` levels deep in a pretty document.
pub(crate) fn write_at<W: Write, T: Serialize + ?Sized>(
    w: &mut W,
    depth: usize,
    value: &T,
) -> io::Result<()> {
    let formatter = Indented {
        depth,
        has_value: false,
    };
    let mut ser = serde_json::Serializer::with_formatter(w, formatter);
    value.serialize(&mut ser).map_err(io::Error::other)
}

/// Writes `,\n  "key": value` (or without the comma, the first field) of
/// the top-level object.
pub(crate) fn write_field<W: Write, T: Serialize + ?Sized>(
    w: &mut W,
    first: bool,
    key: &str,
    value: &T,
) -> io::Result<()> {
    w.write_all(if first { b"{\n  " } else { b",\n  " })?;
    write_at(w, 1, key)?;
    w.write_all(b": ")?;
    write_at(w, 1, value)
}

/// An array of the top-level object written element by element.
pub(crate) struct ArrayWriter {
    len: u64,
}

impl ArrayWriter {
    /// Opens the array after its key (`,\n  "key": [`).
    pub(crate) fn open<W: Write>(w: &mut W, key: &str) -> io::Result<Self> {
        Self::head(w, key)?;
        Ok(Self::detached())
    }

    /// Writes an array's key and opening bracket only.
    pub(crate) fn head<W: Write>(w: &mut W, key: &str) -> io::Result<()> {
        w.write_all(b",\n  ")?;
        write_at(w, 1, key)?;
        w.write_all(b": [")
    }

    /// An array whose elements are written apart from its head (and copied
    /// in after it).
    pub(crate) fn detached() -> Self {
        Self { len: 0 }
    }

    /// Appends one element.
    pub(crate) fn push<W: Write, T: Serialize>(&mut self, w: &mut W, value: &T) -> io::Result<()> {
        w.write_all(if self.len == 0 { b"\n    " } else { b",\n    " })?;
        self.len += 1;
        write_at(w, 2, value)
    }

    /// Closes the array.
    pub(crate) fn close<W: Write>(self, w: &mut W) -> io::Result<()> {
        w.write_all(if self.len == 0 { b"]" } else { b"\n  ]" })
    }
}
