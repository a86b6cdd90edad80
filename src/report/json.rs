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

/// An element of a top-level array, written by hand as serde_json's
/// pretty printer writes it two levels deep (the hot path of a streamed
/// report: one a cycle, one an event).
pub(crate) trait Element {
    /// Writes the element.
    fn write_element<W: Write>(&self, w: &mut W) -> io::Result<()>;
}

/// A number as serde_json writes it: shortest round-trip digits, `null`
/// where not finite.
fn write_f64<W: Write>(w: &mut W, v: f64) -> io::Result<()> {
    if v.is_finite() {
        w.write_all(zmij::Buffer::new().format_finite(v).as_bytes())
    } else {
        w.write_all(b"null")
    }
}

/// An event kind's name, as serde names it (snake case).
pub(crate) fn kind_name(kind: crate::vocabulary::EventKind) -> &'static str {
    use crate::vocabulary::EventKind::*;
    match kind {
        Impulse => "impulse",
        StickToSlip => "stick_to_slip",
        SlipToStick => "slip_to_stick",
        Reversal => "reversal",
    }
}

/// Writes `"key": value` lines of an object two levels deep.
struct Fields<'w, W> {
    w: &'w mut W,
    first: bool,
}

impl<'w, W: Write> Fields<'w, W> {
    fn open(w: &'w mut W) -> io::Result<Self> {
        w.write_all(b"{")?;
        Ok(Self { w, first: true })
    }

    /// The key (plain ASCII, no escapes needed) up to the value.
    fn key(&mut self, key: &str) -> io::Result<&mut W> {
        self.w.write_all(if self.first {
            b"\n      \""
        } else {
            b",\n      \""
        })?;
        self.first = false;
        self.w.write_all(key.as_bytes())?;
        self.w.write_all(b"\": ")?;
        Ok(self.w)
    }

    fn f64(&mut self, key: &str, v: f64) -> io::Result<()> {
        let w = self.key(key)?;
        write_f64(w, v)
    }

    fn u64(&mut self, key: &str, v: u64) -> io::Result<()> {
        let w = self.key(key)?;
        w.write_all(itoa::Buffer::new().format(v).as_bytes())
    }

    /// A string that needs no escapes (an enum's name).
    fn name(&mut self, key: &str, v: &str) -> io::Result<()> {
        let w = self.key(key)?;
        w.write_all(b"\"")?;
        w.write_all(v.as_bytes())?;
        w.write_all(b"\"")
    }

    fn close(self) -> io::Result<()> {
        self.w.write_all(b"\n    }")
    }
}

impl Element for crate::report::Cycle {
    fn write_element<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let mut f = Fields::open(w)?;
        f.u64("index", self.index)?;
        f.f64("t_start", self.t_start)?;
        f.f64("x2_start", self.x2_start)?;
        f.f64("step", self.step)?;
        f.close()
    }
}

impl Element for crate::vocabulary::Event {
    fn write_element<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let mut f = Fields::open(w)?;
        f.f64("t", self.t)?;
        f.u64("cycle", self.cycle)?;
        f.f64("t_cycle", self.t_cycle)?;
        f.name("kind", kind_name(self.kind))?;
        f.name("mode", self.mode.as_str())?;
        f.f64("x1", self.x1)?;
        f.f64("v1", self.v1)?;
        f.f64("x2", self.x2)?;
        f.f64("v2", self.v2)?;
        f.close()
    }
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
    pub(crate) fn push<W: Write, T: Element>(&mut self, w: &mut W, value: &T) -> io::Result<()> {
        w.write_all(if self.len == 0 { b"\n    " } else { b",\n    " })?;
        self.len += 1;
        value.write_element(w)
    }

    /// Closes the array.
    pub(crate) fn close<W: Write>(self, w: &mut W) -> io::Result<()> {
        w.write_all(if self.len == 0 { b"]" } else { b"\n  ]" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::Cycle;
    use crate::vocabulary::Mode;
    use crate::vocabulary::{Event, EventKind};

    /// `value` as serde_json pretty-prints it two levels deep.
    fn by_serde<T: Serialize>(value: &T) -> String {
        let mut out = Vec::new();
        write_at(&mut out, 2, value).unwrap();
        String::from_utf8(out).unwrap()
    }

    fn by_hand<T: Element>(value: &T) -> String {
        let mut out = Vec::new();
        value.write_element(&mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn hand_written_elements_are_serde_json_s() {
        // Integers, subnormals, extremes, signed zeros, non-finite (null).
        let values = [
            0.0,
            -0.0,
            1.0,
            0.1,
            1e-7,
            1.5e16,
            1e21,
            -2.3e-310,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            2.068460095203223e-10,
        ];
        for (i, &v) in values.iter().enumerate() {
            let w = values[(i + 3) % values.len()];
            let c = Cycle {
                index: u64::MAX - i as u64,
                t_start: v,
                x2_start: w,
                step: -v,
            };
            assert_eq!(by_hand(&c), by_serde(&c));
            for kind in [
                EventKind::Impulse,
                EventKind::StickToSlip,
                EventKind::SlipToStick,
                EventKind::Reversal,
            ] {
                for mode in [Mode::Stick, Mode::SlipForward, Mode::SlipBackward] {
                    let state = crate::vocabulary::PhysState {
                        x1: v,
                        v1: w,
                        x2: -w,
                        v2: v * 3.0,
                    };
                    let at = crate::vocabulary::EventTime {
                        t: w,
                        cycle: i as u64 * 1_000_003,
                        t_cycle: v,
                    };
                    let e = Event::new(at, kind, mode, &state);
                    assert_eq!(by_hand(&e), by_serde(&e));
                }
            }
        }
    }
}
