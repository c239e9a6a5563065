//! Rows of a LAS/LAZ file handed over one at a time as they are decoded, and the thread
//! every LAS/LAZ decoding runs on (a deep stack, its panics turned into errors).

use super::{decode, Decoded, LasInfo, ReadOptions};
use crate::scan::{tidy_row, Point, Row};
use crate::{Error, Result};
use std::path::Path;

/// Receives the rows of [`stream_las_rows`], one at a time.
pub type RowSink<'a> = dyn FnMut(&Row) -> Result<()> + 'a;

/// Where the decoder thread hands its rows.
pub(super) type RowSender<'a> = dyn FnMut(Row) -> Result<()> + Send + 'a;

/// Rows in flight between the decoder thread and the caller of [`stream_las_rows`].
const STREAM_ROWS_IN_FLIGHT: usize = 4;

/// Decodes a file with `row` and `column` dimensions row by row, handing each row to
/// `on_row` as soon as the next one starts (points sorted by column, the nearest kept
/// per column, as [`read_las`] gives them), without holding the scan.
///
/// Returns `Ok(None)` when the file cannot be streamed: rows would be virtual or built
/// from rings, or its points are not grouped row by row in one monotonic order. Rows may
/// already have been handed over then; start again with [`read_las`]. Errors are those
/// of [`read_las`] and those `on_row` returns.
///
/// The file is decoded on a thread of its own while `on_row` runs on the caller's, a few
/// rows behind: `on_row` may use rayon even when the caller is a rayon worker (a worker
/// blocked on a thread that waits for the pool would deadlock it).
///
/// [`read_las`]: super::read_las
pub fn stream_las_rows(
    path: &Path,
    opts: &ReadOptions,
    on_row: &mut RowSink<'_>,
) -> Result<Option<LasInfo>> {
    let (tx, rx) = std::sync::mpsc::sync_channel::<Row>(STREAM_ROWS_IN_FLIGHT);
    let decoding = move || {
        let mut send = |row: Row| {
            tx.send(row)
                .map_err(|_| Error::Input("the row consumer stopped".into()))
        };
        decode(path, opts, Some(&mut send))
    };
    // `rx` is dropped when the loop ends, so a stopped consumer stops the decoder at
    // its next row.
    let consuming = move || {
        while let Ok(row) = rx.recv() {
            on_row(&row)?;
        }
        Ok(())
    };
    let (decoded, consumed) = on_decoder_stack_beside(path, decoding, consuming)?;
    consumed?;
    match decoded? {
        Decoded::Streamed(info) => Ok(Some(info)),
        Decoded::NotStreamable => Ok(None),
        Decoded::Scan(_) => unreachable!("a row sink was given"),
    }
}

/// The row being gathered while streaming.
pub(super) struct RowStream<'s, 'a> {
    pub(super) sink: &'s mut RowSender<'a>,
    pub(super) row: Row,
    pub(super) started: bool,
    pub(super) ascending: Option<bool>,
}

impl RowStream<'_, '_> {
    /// Adds a point; `Ok(false)` when rows stop coming in one monotonic order.
    pub(super) fn push(&mut self, p: Point) -> Result<bool> {
        if !self.started {
            self.started = true;
            self.row.index = p.row;
        } else if p.row != self.row.index {
            let up = p.row > self.row.index;
            if self.ascending.is_some_and(|a| a != up) {
                return Ok(false);
            }
            self.ascending = Some(up);
            self.emit()?;
            self.row.index = p.row;
        }
        self.row.points.push(p);
        Ok(true)
    }

    pub(super) fn emit(&mut self) -> Result<()> {
        let hint = self.row.points.len();
        let mut points = std::mem::replace(&mut self.row.points, Vec::with_capacity(hint));
        tidy_row(&mut points);
        (self.sink)(Row {
            index: self.row.index,
            points,
        })
    }
}

/// Stack of the thread that decodes a file. `laz` decodes GPS times recursively, as
/// LASzip does, one level per sequence switch; a corrupt stream switches on and on and
/// went 12–40 MB deep on 1.4–2 kB fuzzer inputs, past the 8 MB of a main thread (a
/// stack overflow cannot be caught). The reservation is virtual: only the depth reached
/// becomes resident.
const DECODER_STACK_BYTES: usize = 512 << 20;

/// Name of the threads that decode LAS/LAZ data (see [`on_decoder_thread`]).
pub(crate) const DECODER_THREAD: &str = "trunkline-las-decoder";

/// True on a thread that decodes LAS/LAZ data. The readers catch the panics of the `laz`
/// decoder there (corrupt compressed data) and return an error naming the file, so a
/// panic hook can keep their default message off the terminal.
pub fn on_decoder_thread() -> bool {
    std::thread::current().name() == Some(DECODER_THREAD)
}

/// Runs `f` (the decoding of `path`) on a thread with [`DECODER_STACK_BYTES`] of stack.
pub(crate) fn on_decoder_stack<T: Send>(
    path: &Path,
    f: impl FnOnce() -> Result<T> + Send,
) -> Result<T> {
    on_decoder_stack_beside(path, f, || ())?.0
}

/// [`on_decoder_stack`], running `meanwhile` on the calling thread until both are done.
/// A panic of the decoder is resumed here.
fn on_decoder_stack_beside<T: Send, R>(
    path: &Path,
    f: impl FnOnce() -> Result<T> + Send,
    meanwhile: impl FnOnce() -> R,
) -> Result<(Result<T>, R)> {
    std::thread::scope(|s| {
        let worker = std::thread::Builder::new()
            .name(DECODER_THREAD.into())
            .stack_size(DECODER_STACK_BYTES)
            .spawn_scoped(s, f)
            .map_err(|e| Error::io(path, e))?;
        let r = meanwhile();
        let t = worker
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        Ok((t, r))
    })
}
