//! Reading request lines with a bound: a line longer than the limit is an
//! error as soon as the limit is passed, so a client cannot make the daemon
//! buffer without end. Cancel-safe: a read interrupted by `select!` keeps
//! what it had and resumes. It notes when the line in progress began, so
//! the server can time out a line that is started but never ended.

use std::time::Instant;

use tokio::io::{AsyncBufRead, AsyncBufReadExt};

/// Why no line came.
#[derive(Debug)]
pub enum LineError {
    /// More than the limit arrived without a newline.
    TooLong {
        limit: usize,
    },
    Io(std::io::Error),
}

/// Reads `\n`-terminated lines of at most `limit` bytes (newline excluded).
#[derive(Debug)]
pub struct LineReader<R> {
    inner: R,
    limit: usize,
    partial: Vec<u8>,
    /// When the first byte of the line in progress arrived.
    began: Option<Instant>,
}

impl<R: AsyncBufRead + Unpin> LineReader<R> {
    pub fn new(inner: R, limit: usize) -> Self {
        LineReader { inner, limit, partial: Vec::new(), began: None }
    }

    /// When the line in progress began; `None` between lines.
    pub fn line_began(&self) -> Option<Instant> {
        self.began
    }

    /// The next line without its `\n` (and `\r`); `None` at end of stream. A
    /// last line without a newline is returned as a line.
    pub async fn next_line(&mut self) -> Result<Option<Vec<u8>>, LineError> {
        loop {
            let available = self.inner.fill_buf().await.map_err(LineError::Io)?;
            if available.is_empty() {
                return Ok((!self.partial.is_empty()).then(|| std::mem::take(&mut self.partial)));
            }
            let (take, complete) = match available.iter().position(|&b| b == b'\n') {
                Some(i) => (i, true),
                None => (available.len(), false),
            };
            if self.partial.len() + take > self.limit {
                self.partial.clear();
                self.began = None;
                return Err(LineError::TooLong { limit: self.limit });
            }
            if self.began.is_none() && take > 0 {
                self.began = Some(Instant::now());
            }
            self.partial.extend_from_slice(&available[..take]);
            self.inner.consume(take + usize::from(complete));
            if complete {
                self.began = None;
                let mut line = std::mem::take(&mut self.partial);
                if line.last() == Some(&b'\r') {
                    line.pop();
                }
                return Ok(Some(line));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn splits_lines_and_enforces_the_limit() {
        let data: &[u8] = b"{\"a\":1}\r\nshort\n0123456789abcdef\nlast";
        let mut r = LineReader::new(tokio::io::BufReader::with_capacity(4, data), 10);
        assert_eq!(r.next_line().await.unwrap().unwrap(), b"{\"a\":1}");
        assert_eq!(r.next_line().await.unwrap().unwrap(), b"short");
        assert!(matches!(r.next_line().await, Err(LineError::TooLong { limit: 10 })));
    }

    #[tokio::test]
    async fn a_last_line_without_newline_counts() {
        let data: &[u8] = b"one\ntwo";
        let mut r = LineReader::new(tokio::io::BufReader::new(data), 10);
        assert_eq!(r.next_line().await.unwrap().unwrap(), b"one");
        assert_eq!(r.next_line().await.unwrap().unwrap(), b"two");
        assert!(r.next_line().await.unwrap().is_none());
    }
}
