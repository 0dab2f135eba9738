//! Buffered standard output that treats a closed pipe (`walker ... | head`) as a normal end.

use std::io::{self, BufWriter, Stdout, Write};

use anyhow::{Context, Result};

pub struct Out {
    inner: BufWriter<Stdout>,
    closed: bool,
}

impl Out {
    pub fn stdout() -> Out {
        Out {
            inner: BufWriter::new(io::stdout()),
            closed: false,
        }
    }

    fn handle(&mut self, result: io::Result<()>) -> Result<()> {
        match result {
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                self.closed = true;
                Ok(())
            }
            // A full disk or a closed file: the run failed, and the message says where.
            other => Ok(other.context("writing to standard output")?),
        }
    }

    pub fn line(&mut self, value: &serde_json::Value) -> Result<()> {
        if self.closed {
            return Ok(());
        }
        let result = serde_json::to_writer(&mut self.inner, value)
            .map_err(io::Error::from)
            .and_then(|()| self.inner.write_all(b"\n"));
        self.handle(result)
    }

    pub fn text(&mut self, text: &str) -> Result<()> {
        self.print(&format!("{text}\n"))
    }

    /// `text` as it is, without a newline added.
    pub fn print(&mut self, text: &str) -> Result<()> {
        if self.closed {
            return Ok(());
        }
        let result = self.inner.write_all(text.as_bytes());
        self.handle(result)
    }

    pub fn flush(&mut self) -> Result<()> {
        if self.closed {
            return Ok(());
        }
        let result = self.inner.flush();
        self.handle(result)
    }
}
